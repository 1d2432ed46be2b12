# gymnasium's FrozenLake-v1 (4x4, slippery; +env.kwargs.map_name=8x8), its exact model.
defaults:
  - family/tabular       # the run's default R (configs/env/family/tabular.yaml)
  - _self_
kind: toy_text           # the schema that checks this file: garnet, toy_text, classic, gym or npz
family: tabular          # which per-family values the algorithm and model files apply (a tabular model)
name: FrozenLake-v1      # the gymnasium id
gamma: 0.9               # the discount (the paper states none; 0.9 is this project's choice)
observation: index       # what the networks see: index (the state, one-hot) or features (the env's own observation)
kwargs: {}               # keyword arguments of gymnasium.make
