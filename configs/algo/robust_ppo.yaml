# Robust PPO (robust_ac.algos.ppo; docs/method.md §6): robust GAE on the R-contaminated TD
# errors (reward r + γR·m, discount γ(1-R)), PPO's clipped surrogate, and the D term from
# copies restarted at nature's worst state. ppo.yaml extends this file at train_R = 0.
# The values per env family (env.family) live in `families`, as RL Zoo keeps ppo.yml per env;
# every key below reads its family's value. How they were chosen: docs/results.md.
defaults:
  - /model@_global_.model: ppo
  - _self_
name: robust_ppo
train_R: ${R}         # ppo: 0.0
train_sigma: inf      # the worst value m as the hard min; finite: the σ soft-min (as srac)
families:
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
    d_term: false     # κ = γR/(1-γ) ≈ 10 at γ = 0.99 puts 91% of the step on the worst state: Pendulum R = 0.1 -1032 with D, -185 without (docs/results.md)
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
iterations: ${.families.${env.family}.iterations}  # the budget: iterations x n_envs x n_steps env steps
n_envs: ${.families.${env.family}.n_envs}          # copies stepped together (B)
n_steps: ${.families.${env.family}.n_steps}        # steps per copy per rollout (T)
batch_size: ${.families.${env.family}.batch_size}  # minibatch size
n_epochs: ${.families.${env.family}.n_epochs}      # passes over each rollout
learning_rate: ${.families.${env.family}.learning_rate}  # Adam's step (eps 1e-5, one optimiser for both networks)
lr_schedule: linear   # constant | linear: the step decays linearly to 0 over the budget (RL Zoo's lin_)
clip_range: 0.2       # PPO's ε
clip_schedule: constant  # constant | linear
gae_lambda: ${.families.${env.family}.gae_lambda}  # robust GAE(λ): factor γ(1-R)λ
ent_coef: ${.families.${env.family}.ent_coef}      # entropy bonus
vf_coef: 0.5          # the value loss's weight
max_grad_norm: 0.5    # gradient-norm clipping
normalize_advantage: true   # per minibatch (SB3, CleanRL)
normalize_obs: true   # running observation normalisation (feature observations; saved with the policy)
normalize_reward: ${.families.${env.family}.normalize_reward}  # SB3 VecNormalize's reward scaling
log_std_init: 0.0     # Box actions: the Gaussian's initial log-std (SB3, CleanRL)
d_term: ${.families.${env.family}.d_term}  # false: no copies restart at the worst state (only B; shows what D does)
d_share: 0.25         # share of the copies that estimate D while nature's worst is a state
state_weighting: ${.families.${env.family}.state_weighting}  # visited: PPO's on-policy states | discounted: restarts w.p. 1-γ(1-R) per step (Theorem 3.2's d_μ)
mu: ${.families.${env.family}.mu}  # rho | uniform (tabular envs): where the B copies start and restart (the paper's optimisation measure, §3)
worst_over: auto      # auto: every state of a tabular env, else the worst-state memory | all | memory
memory_size: 1024     # capacity of the worst-state memory (an optimistic adversary: W is a subset of S)
