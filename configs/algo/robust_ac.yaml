# Algorithm 4: robust actor-critic (batched robust TD critic, geometric-horizon actor),
# model-free: only the nominal kernel is sampled. Defaults chosen by measurement; the
# paper's literal algorithm is: optimizer=sgd mu=rho td_restart=0 td_batch=1.
# ac, srac and rarl extend this file: the actor-critic values live here only.
# The values per env family (env.family) live in `families`, as RL Zoo keeps a file per env;
# the keys below that read `${.families.${env.family}.<key>}` take their family's value, and
# algo.<key>=... on the command line sets one for a run. How they were chosen: docs/notes/probe_history.md.
# Model: MLP actor and MLP critic (sizes per env family in configs/model/mlp.yaml).
defaults:
  - /model@_global_.model: mlp
  - _self_
name: robust_ac        # the algorithm (choose it with algo=<name>)
train_R: ${R}            # the radius the method trains against (ac: 0, the nominal model)
train_sigma: inf         # the soft-min temperature of the robust TD target (inf: the hard min; srac: sigma)
families:                # the values per env family that the keys below read
  tabular:               # Garnet, toy-text, npz: measured on the paper's Garnets, not tuned per env
    iterations: 1000     # 1000 vs 500 over the whole tabular study
    actor_lr: 0.01
    critic_lr: 0.01
    pairs: 512
    critic_steps: 30     # the paper runs Alg. 3 30 times per iteration
    td_restart: 0.02     # exploring starts from the uniform mu
    value_scale: fixed   # the paper's critic
    lr_schedule: constant
    critic_lr_schedule: linear  # Adam's TD noise floor is proportional to its step
    actor_step: mirror   # the paper's figures pin gradient
    actor_steps: 3       # chosen on FrozenLake 4x4, CliffWalking, G(30,20) seeds 0-1 at R = 0.1
    td_explore: 0.2      # Q is fitted at every action the mirror step reads
    td_replay: 0
    vine_horizon: 0
    ent_coef: 0.0
  discrete:              # classic control with Discrete actions and env=gym: chosen on CartPole (R = 0.05) and Acrobot (R = 0)
    iterations: 500
    actor_lr: 0.001
    critic_lr: 0.001
    pairs: 2048
    critic_steps: 30
    td_restart: 0.0      # no state table, so no uniform mu for exploring starts
    value_scale: auto    # r/(1-γ) is ~100 here while an MLP starts near 0
    lr_schedule: linear
    critic_lr_schedule: constant
    actor_step: clipped  # Acrobot seed 1 never reached the goal with Alg. 4's gradient step
    actor_steps: 10
    td_explore: 0.0
    td_replay: 0
    vine_horizon: 50
    ent_coef: 0.01       # CleanRL's discrete-action default; it kept Acrobot R = 0.1 from collapsing to a deterministic policy
  box:                   # Box actions (Pendulum, env=gym_box): chosen on Pendulum at R = 0.1
    iterations: 500
    actor_lr: 0.001
    critic_lr: 0.0003
    pairs: 2048
    critic_steps: 300    # Q(s, a) needs them: its action differences are small
    td_restart: 0.0
    value_scale: auto
    lr_schedule: linear
    critic_lr_schedule: constant
    actor_step: clipped
    actor_steps: 10      # PPO's 10 epochs
    td_explore: 0.0
    td_replay: 100000
    vine_horizon: 50
    ent_coef: 0.0        # CleanRL's continuous-action default
iterations: ${.families.${env.family}.iterations}  # the default budget in iterations, when the top-level iterations is null
optimizer: adam          # the actor's optimiser: adam, or sgd (the paper's step, which stalls on G(30,20) with the MLP actor)
critic_optimizer: null   # the critic's optimiser: sgd or adam (null: the same as optimizer)
actor_lr: ${.families.${env.family}.actor_lr}  # the actor's step size
critic_lr: ${.families.${env.family}.critic_lr}  # the critic's step size
critic_steps: ${.families.${env.family}.critic_steps}  # T_c, the robust TD updates per iteration
td_batch: 256            # transitions per TD update from persistent chains (1: the paper's sequential TD)
pairs: ${.families.${env.family}.pairs}  # M, the trajectory pairs per actor step (all advance as one batch)
mu: uniform              # where the B trajectories start: uniform over states on tabular envs and the TD chains' states elsewhere, or rho (Alg. 4 literally)
td_restart: ${.families.${env.family}.td_restart}  # per-step chance that a TD chain restarts, from mu on tabular envs and from the worst-state memory elsewhere (0: Alg. 3)
lr_schedule: ${.families.${env.family}.lr_schedule}  # the actor's step over the budget: constant, or linear (decays to 0, RL Zoo's lin_)
critic_lr_schedule: ${.families.${env.family}.critic_lr_schedule}  # the critic's step over the budget: constant, or linear (decays to 0)
actor_steps: ${.families.${env.family}.actor_steps}  # optimiser steps per iteration on the same trajectory ends (Alg. 4: 1)
value_scale: ${.families.${env.family}.value_scale}  # the critic's units: fixed (Q is the MLP, the paper's) or auto (Q = m/(1-γ) + s/(1-γ)·MLP, m and s the mean and RMS of the initial policy's rewards)
actor_step: ${.families.${env.family}.actor_step}  # the actor's step rule: gradient (Alg. 4's B + κD), natural (its softmax natural-gradient form), mirror (π fitted to rpg's mirror-descent step; discrete actions), pathwise (through Q(s, a); Box actions) or clipped (the likelihood-ratio form with PPO's clipped ratio)
vine_horizon: ${.families.${env.family}.vine_horizon}  # with actor_step=clipped, H > 0 scores each drawn action by an H-step rollout with shared noise (the critic's V at step H) instead of the critic's Q (0: the critic, Alg. 4)
clip_range: 0.2          # PPO's ε for actor_step=clipped, the ratio's trust region over the actor_steps on one sample
ent_coef: ${.families.${env.family}.ent_coef}  # PPO's entropy bonus β·H(π(.|S)) per end for actor_step=clipped, in the normalised advantages' units (0: none, Alg. 4)
mirror_eta: 1.0          # the step η of the mirror target π ∝ π_t·exp(η·Â) for actor_step=mirror (rpg's eta)
mirror_fit: gated        # how actor_step=mirror fits π_θ to its target: gated (least squares on the logits where the critic's greedy gain exceeds twice its last change, cross-entropy elsewhere; docs/method.md §4), cross_entropy or logits
mirror_mix: 0.0          # the share ε of the uniform policy in the mirror target's starting point (1-ε)·π_t + ε/A, so no action's target mass falls below about ε/(A·e^η)
td_replay: ${.families.${env.family}.td_replay}  # N > 0: each TD update fits a batch drawn from the last N transitions, experience replay whose fixed point is still Q^π (0: Alg. 3)
td_explore: ${.families.${env.family}.td_explore}  # the chance that a TD chain's action is uniform instead of π's, while the target still uses π (0: Alg. 3)
worst_over: auto         # where V* and x_0 are taken: auto (every state of a tabular env, else the worst-state memory), all, batch or memory
memory_size: 1024        # the capacity of the worst-state memory, an optimistic adversary since it is a subset of S
max_horizon: 10000       # the cap on the geometric horizon T, a safety net
