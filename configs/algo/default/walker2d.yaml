# env=walker2d without algo=: robust PPO (the sample-efficient estimator of the robust gradient)
defaults:
  - /algo/robust_ppo@_here_
