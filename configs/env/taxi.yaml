# gymnasium's Taxi-v4, its exact model (unwrapped.P); nature may move the taxi to any state.
kind: toy_text      # the schema: garnet | toy_text | classic | gym | npz
name: Taxi-v4       # the gymnasium id
gamma: 0.9        # the paper does not state its discount; 0.9 is this project's choice
policy_hidden: [15]   # the paper's actor sizes
critic_hidden: [20]
observation: index    # index: the state (one-hot in the networks) | features: the env's own
kwargs: {}            # keyword arguments of gymnasium.make
