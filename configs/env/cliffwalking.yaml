# gymnasium's CliffWalking-v1, its exact model.
kind: toy_text      # the schema: garnet | toy_text | classic | gym | npz
name: CliffWalking-v1 # the gymnasium id
gamma: 0.9        # the paper does not state its discount; 0.9 is this project's choice
policy_hidden: [15]   # the paper's actor sizes
critic_hidden: [20]
observation: index    # index: the state (one-hot in the networks) | features: the env's own
kwargs: {}            # keyword arguments of gymnasium.make
