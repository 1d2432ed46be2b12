# Algorithm 1: exact robust policy (sub)gradient ascent (Theorem 3.2). The default step is
# scale-free policy mirror descent (step: pmd); algo.step=paper is the paper's projected step.
# Needs the tabular model. Model: the direct class (model=softmax also works; model=mlp with algo.step=paper).
defaults:
  - /model@_global_.model: direct
  - _self_
name: rpg
train_R: ${R}       # trains against the evaluation radius
train_sigma: inf    # hard min
step: pmd           # pmd: robust policy mirror descent on the normalized advantage, independent of the reward scale (direct: projected, softmax: natural PG) | paper: Alg. 1, theta + lr * grad J
eta: 1.0            # pmd: the step on the advantage normalized to [-1, 1] per state (dimensionless)
lr: 0.1             # paper: the step on the raw gradient (its effect scales with the rewards)
schedule: constant  # constant | robbins_monro (lr or eta / (t+1)^rm_exponent)
rm_exponent: 0.75   # Robbins-Monro exponent, in (1/2, 1]
mu: uniform         # optimisation measure (paper §3); rho: the performance measure itself
iterations: 1000
