# Algorithm 2: smoothed robust policy gradient (Theorem 5.1) with soft-min temperature sigma.
defaults:
  - rpg_schema
  - _self_
name: srpg
train_R: ${R}       # trains against the evaluation radius
train_sigma: ${sigma} # the soft-min temperature (Theorem 5.1)
lr: 0.1
schedule: constant  # constant | robbins_monro (lr / (t+1)^kappa)
kappa: 0.75
mu: uniform         # optimisation measure (paper §3); rho: the performance measure itself
iterations: 1000
