# Algorithm 6: smoothed robust actor-critic, tabular: direct policy (projected onto the
# simplex), Q-table critic, smoothed robust TD (Alg. 5) at train_sigma. The other values
# are robust_ac.yaml's. Alg. 6's projected gradient step on every env: the tabular family's
# mirror step is for the MLP and softmax classes.
defaults:
  - robust_ac
  - override /model@_global_.model: direct
  - _self_
name: srac
train_sigma: ${sigma}    # the soft-min temperature of the smoothed robust TD target, the run's sigma
optimizer: sgd           # projected SGD, the paper's step (Adam is no projection method)
actor_lr: 2.0            # the actor's step size, large for the direct class since the projection bounds each step
critic_lr: 20.0          # the critic's step on the batch-mean TD loss (about 0.08 per transition with td_batch 256)
iterations: 300          # the default budget in iterations, when the top-level iterations is null
actor_step: gradient     # Alg. 6's projected gradient step
actor_steps: 1           # one optimiser step per iteration (Alg. 6)
td_explore: 0.0          # TD chains follow π (Alg. 5)
critic_lr_schedule: constant  # the critic's constant step (Alg. 5)
