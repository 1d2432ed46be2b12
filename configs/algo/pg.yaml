# Vanilla policy gradient: the rpg code with training robustness 0.
defaults:
  - rpg_schema
  - _self_
name: pg
train_R: 0.0        # vanilla: trains against the nominal model only; still evaluated at R
train_sigma: inf    # hard min
lr: 0.1
schedule: constant  # constant | robbins_monro (lr / (t+1)^kappa)
kappa: 0.75
mu: uniform         # optimisation measure (paper §3); rho: the performance measure itself
iterations: 1000
