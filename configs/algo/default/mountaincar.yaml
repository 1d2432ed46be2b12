# env=mountaincar without algo=: the paper's robust actor-critic (Alg. 4)
defaults:
  - /algo/robust_ac@_here_
