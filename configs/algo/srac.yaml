# Algorithm 6: smoothed robust actor-critic, tabular: direct policy (projected onto the
# simplex), Q-table critic, smoothed robust TD (Alg. 5) at train_sigma.
defaults:
  - actor_critic_schema
  - _self_
name: srac
train_R: ${R}
train_sigma: ${sigma}   # the soft-min temperature (inf: hard min)
optimizer: sgd        # projected SGD, as the paper (adam: not a projection method)
critic_optimizer: null  # null: the same as optimizer
actor_lr: 2.0         # the direct class: large steps are fine (the projection bounds them)
critic_lr: 20.0       # SGD on the batch-mean TD loss: ~0.08 per transition with td_batch 256
critic_steps: 30      # T_c robust TD updates per iteration (the paper runs Alg. 3 30 times)
td_batch: 256         # transitions per TD update (persistent chains); 1: the paper's sequential TD
pairs: 512            # M trajectory pairs per actor step (cheap: all advance as one batch)
mu: uniform           # s_0 ~ mu for B (optimisation measure, paper §3); rho: Alg. 4 literally
td_restart: 0.02      # per-step chance a TD chain restarts from mu (exploring starts); 0: Alg. 3
worst_over: all       # V* over all states | batch (an approximation for large state spaces)
max_horizon: 10000    # cap on the geometric horizon T (a safety net)
iterations: 300
