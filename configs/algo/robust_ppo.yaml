# Robust PPO (robust_ac.algos.ppo; docs/method.md §6): robust GAE on the R-contaminated TD
# errors (reward r + γR·m, discount γ(1-R)), PPO's clipped surrogate, and the D term from
# copies restarted at nature's worst state. ppo.yaml extends this file at train_R = 0.
# The values per env family (env.family) live in `families`, as RL Zoo keeps a file per env;
# the keys below that read `${.families.${env.family}.<key>}` take their family's value, and
# algo.<key>=... on the command line sets one for a run. How they were chosen: docs/notes/lab_record.md.
defaults:
  - /model@_global_.model: ppo
  - _self_
name: robust_ppo         # the algorithm (choose it with algo=<name>)
train_R: ${R}            # the radius the method trains against (ppo: 0, the nominal model)
train_sigma: inf         # the soft-min temperature of the worst value m (inf: the hard min; finite: the σ soft-min, as srac)
families:                # the values per env family that the keys below read
  discrete:           # classic control with Discrete actions (CartPole, Acrobot, MountainCar, env=gym)
    iterations: 200
    n_envs: 32
    n_steps: 64
    batch_size: 512
    n_epochs: 4
    learning_rate: 0.001
    gae_lambda: 0.95
    ent_coef: 0.0
    normalize_reward: true
    mu: rho
    state_weighting: visited
    d_term: true
  box:                # Box actions (Pendulum, env=gym_box)
    iterations: 60
    n_envs: 32
    n_steps: 256
    batch_size: 1024
    n_epochs: 10
    learning_rate: 0.001
    gae_lambda: 0.95
    ent_coef: 0.0
    normalize_reward: true
    mu: rho
    state_weighting: visited
    d_term: false     # κ = γR/(1-γ) ≈ 10 at γ = 0.99 puts 91% of the step on the worst state: Pendulum R = 0.1 -1032 with D, -185 without (docs/notes/lab_record.md)
  tabular:            # Garnet, toy-text, npz (one-hot states; exact evaluation)
    iterations: 100
    n_envs: 64
    n_steps: 64
    batch_size: 512
    n_epochs: 4
    learning_rate: 0.001
    gae_lambda: 0.95
    ent_coef: 0.0
    normalize_reward: false
    mu: uniform       # exploring starts: every state's value is learned (nature's worst may be unreachable from ρ)
    state_weighting: discounted
    d_term: true
iterations: ${.families.${env.family}.iterations}  # the default budget in iterations (iterations × n_envs × n_steps env steps), when the top-level iterations is null
n_envs: ${.families.${env.family}.n_envs}  # B, the env copies stepped together
n_steps: ${.families.${env.family}.n_steps}  # T, the steps per copy in one rollout
batch_size: ${.families.${env.family}.batch_size}  # the minibatch size of the PPO epochs
n_epochs: ${.families.${env.family}.n_epochs}  # the passes over each rollout
learning_rate: ${.families.${env.family}.learning_rate}  # Adam's step size (eps 1e-5, one optimiser for both networks)
lr_schedule: linear      # the step over the budget: constant, or linear (decays to 0, RL Zoo's lin_)
clip_range: 0.2          # PPO's ε, the ratio's trust region
clip_schedule: constant  # ε over the budget: constant, or linear (decays to 0)
gae_lambda: ${.families.${env.family}.gae_lambda}  # λ of robust GAE, whose per-step factor is γ(1-R)λ
ent_coef: ${.families.${env.family}.ent_coef}  # the weight of the entropy bonus in the loss
vf_coef: 0.5             # the weight of the value loss in the loss
max_grad_norm: 0.5       # the gradient norm at which gradients are clipped
normalize_advantage: true  # whether advantages are normalised per minibatch (SB3, CleanRL)
normalize_obs: true      # whether feature observations are normalised by running statistics, which are saved with the policy
normalize_reward: ${.families.${env.family}.normalize_reward}  # whether rewards are scaled as SB3's VecNormalize scales them
log_std_init: 0.0        # the Gaussian policy's initial log-std on Box actions (SB3, CleanRL)
d_term: ${.families.${env.family}.d_term}  # whether copies restart at nature's worst state to estimate the D term (false: B only, which shows what D does)
d_share: 0.25            # the share of the copies that estimate D while nature's worst is a state
state_weighting: ${.families.${env.family}.state_weighting}  # which states the gradient averages over: visited (PPO's on-policy states) or discounted (restarts w.p. 1-γ(1-R) per step, Theorem 3.2's d_μ)
mu: ${.families.${env.family}.mu}  # where the B copies start and restart: rho, or uniform over states on tabular envs (the paper's optimisation measure, §3)
worst_over: auto         # where m and the worst state are taken: auto (every state of a tabular env, else the worst-state memory), all or memory
memory_size: 1024        # the capacity of the worst-state memory, an optimistic adversary since it is a subset of S
