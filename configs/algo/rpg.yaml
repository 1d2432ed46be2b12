# Algorithm 1: projected robust policy (sub)gradient ascent, exact gradient (Theorem 3.2).
defaults:
  - rpg_schema
  - _self_
name: rpg
train_R: ${R}       # trains against the evaluation radius
train_sigma: inf    # hard min
lr: 0.1
schedule: constant  # constant | robbins_monro (lr / (t+1)^kappa)
kappa: 0.75
mu: uniform         # optimisation measure (paper §3); rho: the performance measure itself
iterations: 1000
