# Algorithm 4: robust actor-critic (batched robust TD critic, geometric-horizon actor),
# model-free: only the nominal kernel is sampled. Defaults chosen by measurement; the
# paper's literal algorithm is: optimizer=sgd mu=rho td_restart=0 td_batch=1.
# ac, srac and rarl extend this file: the actor-critic values live here only.
# Model: MLP actor and MLP critic (sizes from the env: the paper's 15/20 on its envs).
defaults:
  - /model@_global_.model: mlp
  - _self_
name: robust_ac
train_R: ${R}         # ac: 0.0 (vanilla trains against the nominal model)
train_sigma: inf      # srac: ${sigma}
optimizer: adam       # sgd (the paper's step) | adam; sgd stalls on G(30,20) with the MLP actor
critic_optimizer: null  # null: the same as optimizer
actor_lr: ${env.actor_lr}    # the env family's Adam step sizes (configs/env/*.yaml)
critic_lr: ${env.critic_lr}
critic_steps: ${env.critic_steps}  # T_c robust TD updates per iteration (the env family's: the paper runs Alg. 3 30 times)
td_batch: 256         # transitions per TD update (persistent chains); 1: the paper's sequential TD
pairs: ${env.pairs}   # M trajectory pairs per actor step (the env family's; all advance as one batch)
mu: uniform           # s_0 ~ mu for B (paper §3): uniform over states (tabular), the TD chains' states elsewhere; rho: Alg. 4 literally
td_restart: ${env.td_restart}  # per-step chance a TD chain restarts: from mu on tabular envs (exploring starts), from the worst-state memory elsewhere; 0: Alg. 3
lr_schedule: ${env.lr_schedule}  # constant | linear: the actor's step decays linearly to 0 over the budget (RL Zoo's lin_)
critic_lr_schedule: ${env.critic_lr_schedule}  # constant | linear: the critic's step decays likewise (Adam's TD noise floor is proportional to its step)
actor_steps: ${env.actor_steps}  # optimiser steps per iteration on the same trajectory ends (Alg. 4: 1)
value_scale: ${env.value_scale}  # fixed: Q = MLP (the paper) | auto: Q = m/(1-γ) + s/(1-γ) MLP, m, s the mean and RMS of the initial policy's rewards
actor_step: ${env.actor_step}  # the env family's; gradient: Alg. 4's B + κD (likelihood-ratio form for continuous actions) | natural: its softmax natural-gradient form (discrete) | mirror: fit π to rpg's scale-free mirror-descent step at the same states (discrete) | pathwise: reparameterised through Q(s, a) (continuous) | clipped: the likelihood-ratio form with PPO's clipped ratio (any actions)
vine_horizon: ${env.vine_horizon}  # the env family's; H > 0 (actor_step=clipped): score each drawn action by an H-step rollout from the end state (shared noise; the critic's V at step H) instead of the critic's Q; 0: the critic (Alg. 4)
clip_range: 0.2       # actor_step=clipped: PPO's ε, the ratio's trust region for the actor_steps on one sample
ent_coef: ${env.ent_coef}  # the env family's; actor_step=clipped: PPO's entropy bonus β H(π(.|S)) per end, in the normalised advantages' units (0: none, Alg. 4)
mirror_eta: 1.0       # actor_step=mirror: the step η of the target π ∝ π_t exp(η Â) (rpg's eta)
mirror_fit: gated     # actor_step=mirror: how π_θ is fitted to the target: gated (least squares on the logits where the critic's greedy gain exceeds twice its last change, cross-entropy elsewhere; docs/method.md §4) | cross_entropy (Σ π' log π_θ everywhere) | logits (least squares everywhere)
mirror_mix: 0.0       # actor_step=mirror: ε > 0: the target's step starts from (1-ε) π_t + ε/A (fixed share), so no action's target mass falls below ~ε/(A e^η)
td_replay: ${env.td_replay}  # the env family's; N > 0: each TD update fits a batch drawn from the last N transitions (experience replay; Q^π still the fixed point); 0: Alg. 3
td_explore: ${env.td_explore}  # the env family's; chance a TD chain's action is uniform instead of π's (the target still uses π: Q^π); 0: Alg. 3
worst_over: auto      # auto: all states on a tabular env (Alg. 3), the worst-state memory elsewhere | all | batch | memory
memory_size: 1024     # capacity of the worst-state memory (an optimistic adversary: W is a subset of S)
max_horizon: 10000    # cap on the geometric horizon T (a safety net)
iterations: ${env.ac_iterations}  # the env family's budget (configs/env/*.yaml)
