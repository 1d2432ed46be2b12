# gymnasium's FrozenLake-v1 (4x4, slippery; +env.kwargs.map_name=8x8), its exact model.
kind: toy_text      # the schema: garnet | toy_text | classic | gym | npz
name: FrozenLake-v1 # the gymnasium id
gamma: 0.9        # the paper does not state its discount; 0.9 is this project's choice
policy_hidden: [15]   # the paper's actor sizes
critic_hidden: [20]
observation: index    # index: the state (one-hot in the networks) | features: the env's own
kwargs: {}            # keyword arguments of gymnasium.make
