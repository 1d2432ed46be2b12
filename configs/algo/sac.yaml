# SAC: robust SAC at train_R = 0, where the target is SAC's (Haarnoja et al. 2018; SB3's SAC).
defaults:
  - robust_sac
  - _self_
name: sac           # the algorithm (choose it with algo=<name>)
train_R: 0.0         # vanilla: trains against the nominal model (evaluated at the run R)
