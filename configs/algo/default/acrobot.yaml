# env=acrobot without algo=: robust PPO (the sample-efficient estimator of the same gradient)
defaults:
  - /algo/robust_ppo@_here_
