# gymnasium's Acrobot-v1, batched in torch with gymnasium's exact dynamics (robust_ac.envs.classic).
defaults:
  - family/discrete      # the run's default R (configs/env/family/discrete.yaml)
  - _self_
kind: classic            # the schema that checks this file: garnet, toy_text, classic, gym or npz
family: discrete         # which per-family values the algorithm and model files apply (Discrete actions)
name: Acrobot-v1         # the gymnasium id
gamma: 0.99              # the discount, the usual one of classic control
max_episode_steps: null  # the time limit in steps, a truncation that bootstraps (null: gymnasium's)
params: {}               # physical parameters that differ from gymnasium's, by name (link_length_1, link_length_2, link_mass_1, link_mass_2)
