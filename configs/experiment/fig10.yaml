# @package _global_
# Figure 10 (appendix): robust vs vanilla actor-critic on Garnet G(30,10), DIRECT policy
# and MLP critic (20), R in {0.15, 0.2}.
# python train.py -m +experiment=fig10   (scripts/reproduce.py fig10 runs it and draws the figure)
# Model-free robust actor-critic (Alg. 4) vs vanilla actor-critic (train_R = 0), both
# evaluated exactly at R. One Garnet instance (env.seed = 0); the seeds are training seeds.
defaults:
  - override /env: garnet
  - override /algo: robust_ac
model:
  policy: direct       # the paper's appendix: direct parameterisation, projected ascent
  critic: mlp
algo:
  # the paper's Alg. 4 actor and critic steps (the tabular family's defaults are newer)
  actor_step: gradient
  actor_steps: 1
  td_explore: 0.0
  critic_lr_schedule: constant
  # The actor takes the paper's projected gradient step (SGD): with robust_ac's default Adam,
  # the per-coordinate scaling makes the steps of one state's actions (all of the same sign:
  # Q > 0) equal, and the simplex projection cancels them, so the direct policy never moves.
  optimizer: sgd
  critic_optimizer: adam  # the critic keeps robust_ac's default
  actor_lr: 0.05          # the project's SGD actor step (ActorCriticConfig default); not tuned
env:
  n_states: 30
  n_actions: 10
  reward: paper        # the paper's reward; scripts/reproduce.py also runs env.reward=random
  seed: 0
iterations: 300        # the paper does not state its budget; 300 fits a 2-core machine
log_every: 10
save_policies: true    # policies.npz for the paper's Alg. 5 estimate of J
progress: false
threads: 1
hydra:
  sweep:
    subdir: ${algo.name}_R${R}_s${seed}
  sweeper:
    params:
      algo: robust_ac,ac
      R: 0.15,0.2
      seed: range(0,5)
