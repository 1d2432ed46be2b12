# Algorithm 6: smoothed robust actor-critic, tabular: direct policy (projected onto the
# simplex), Q-table critic, smoothed robust TD (Alg. 5) at train_sigma. The other values
# are robust_ac.yaml's.
defaults:
  - robust_ac
  - override /model@_global_.model: direct
  - _self_
name: srac
train_sigma: ${sigma}   # the soft-min temperature (inf: hard min)
optimizer: sgd        # projected SGD, as the paper (adam: not a projection method)
actor_lr: 2.0         # the direct class: large steps are fine (the projection bounds them)
critic_lr: 20.0       # SGD on the batch-mean TD loss: ~0.08 per transition with td_batch 256
iterations: 300
# Alg. 6's gradient step on every env (the tabular family's mirror step is for the MLP and
# softmax classes; srac's direct class takes the projected gradient)
actor_step: gradient
actor_steps: 1
td_explore: 0.0
critic_lr_schedule: constant
