# Algorithm 4: robust actor-critic (batched robust TD critic, geometric-horizon actor),
# model-free: only the nominal kernel is sampled. Defaults chosen by measurement; the
# paper's literal algorithm is: optimizer=sgd mu=rho td_restart=0 td_batch=1.
# Default classes (model.policy/critic null): MLP actor [15] and MLP critic [20], the paper's
# G(30,20) setup. On Taxi the MLP critic's generalisation keeps the actor at the "never pick
# up or drop off" policy (score 0.899 at R=0.1): use model.critic=tabular there.
defaults:
  - actor_critic_schema
  - _self_
name: robust_ac
train_R: ${R}        # ac: 0.0 (vanilla trains against the nominal model)
train_sigma: inf      # srac: ${sigma}
optimizer: adam       # sgd (the paper's step) | adam; sgd stalls on G(30,20) with the MLP actor
critic_optimizer: null  # null: the same as optimizer
actor_lr: 0.01
critic_lr: 0.01
critic_steps: 30      # T_c robust TD updates per iteration (the paper runs Alg. 3 30 times)
td_batch: 256         # transitions per TD update (persistent chains); 1: the paper's sequential TD
pairs: 512            # M trajectory pairs per actor step (cheap: all advance as one batch)
mu: uniform           # s_0 ~ mu for B (optimisation measure, paper §3); rho: Alg. 4 literally
td_restart: 0.02      # per-step chance a TD chain restarts from mu (exploring starts); 0: Alg. 3
worst_over: all       # V* over all states | batch (an approximation for large state spaces)
max_horizon: 10000    # cap on the geometric horizon T (a safety net)
iterations: 500
