# Algorithm 1: projected robust policy (sub)gradient ascent, exact gradient (Theorem 3.2).
# Needs the tabular model. Model: the direct class (model=softmax or model=mlp also work).
defaults:
  - /model@_global_.model: direct
  - _self_
name: rpg
train_R: ${R}       # trains against the evaluation radius
train_sigma: inf    # hard min
lr: 0.1
schedule: constant  # constant | robbins_monro (lr / (t+1)^rm_exponent)
rm_exponent: 0.75   # Robbins-Monro exponent, in (1/2, 1]
mu: uniform         # optimisation measure (paper §3); rho: the performance measure itself
iterations: 1000
