# Algorithm 1: exact robust policy (sub)gradient ascent (Theorem 3.2). The default step is
# scale-free policy mirror descent (step: pmd); algo.step=paper is the paper's projected step.
# Needs the tabular model. Model: the direct class (model=softmax also works; model=mlp with algo.step=paper).
defaults:
  - /model@_global_.model: direct
  - _self_
name: rpg                # the algorithm (choose it with algo=<name>)
train_R: ${R}            # the radius the method trains against (pg: 0, the nominal model)
train_sigma: inf         # the soft-min temperature of the robust gradient (inf: the hard min; srpg: sigma)
step: pmd                # the step rule: pmd (robust policy mirror descent on the normalised advantage, independent of the reward scale) or paper (Alg. 1, θ + lr·∇J, projected)
eta: 1.0                 # the pmd step on the advantage normalised to [-1, 1] per state, a dimensionless number
lr: 0.1                  # the paper step's size on the raw gradient, whose effect scales with the rewards
schedule: constant       # the step over the iterations: constant, or robbins_monro (lr or eta divided by (t+1)^rm_exponent)
rm_exponent: 0.75        # the Robbins-Monro exponent, in (1/2, 1]
mu: uniform              # the optimisation measure (paper §3): uniform, or rho (the performance measure itself)
iterations: 1000         # the default budget in iterations, when the top-level iterations is null
