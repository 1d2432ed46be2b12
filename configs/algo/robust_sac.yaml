# Robust SAC (robust_ac.algos.sac; docs/method.md §8), Box actions only: SAC whose critics fit
# the R-contaminated soft-Q target r + γR·m + γ(1-R)(1-terminated)(min Q̄(s',a') - α log π(a'|s')),
# m the worst soft value over the worst-state memory. sac.yaml extends this file at train_R = 0.
# The values are RL Zoo's SAC settings for Pendulum-v1 (hyperparams/sac.yml: learning_rate 1e-3,
# 20000 steps, every other key SB3's SAC default) spread over n_envs batched copies at the
# same gradient steps per env transition (how they were chosen: docs/notes/lab_record.md).
defaults:
  - /model@_global_.model: sac
  - _self_
name: robust_sac    # the algorithm (choose it with algo=<name>)
train_R: ${R}         # sac: 0.0
train_sigma: inf      # m as the hard min over the memory; finite: the σ soft-min
iterations: 100       # the budget: iterations x n_steps x n_envs env steps (20000, RL Zoo's Pendulum budget)
n_envs: 4             # copies stepped together (B)
n_steps: 50           # collector steps per iteration (each B transitions, then their gradient steps)
buffer_size: 1000000  # replay buffer capacity in transitions (SB3's default; saved in the checkpoint)
learning_starts: 100  # transitions of uniform actions before the first gradient step (SB3's default)
batch_size: 256       # transitions per gradient step (SB3's default)
gradient_steps: 1.0   # gradient steps per env transition (SB3's train_freq 1, gradient_steps 1)
learning_rate: 0.001  # Adam's step for the actor, the critics and α (RL Zoo's Pendulum value)
tau: 0.005            # Polyak step of the target critics (SB3's default)
ent_coef_init: 1.0    # α at the start, tuned towards the target entropy -dim(A) (SB3's 'auto')
worst_over: auto      # auto: every state of a tabular env, else the worst-state memory | all | memory
memory_size: 256      # capacity of the worst-state memory (an optimistic adversary: W is a subset of S)
worst_every: 100      # gradient steps between re-computations of m (the target critics move by τ a step)
value_samples: 8      # draws of π per memory state in V̄(s) = E_a[min_i Q̄_i(s,a) - α log π(a|s)]
