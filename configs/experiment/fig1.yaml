# @package _global_
# Figure 1: robust vs non-robust policy gradient on Garnet G(12,6), R in {0, 0.1, 0.15, 0.25}.
# python train.py -m +experiment=fig1   (scripts/reproduce.py fig1 runs it and draws the figure)
# Exact robust policy gradient (Alg. 1, direct policy) vs vanilla PG, evaluated exactly at R.
# Both are deterministic given the MDP, so the seeds vary the Garnet instance (env.seed).
defaults:
  - override /env: garnet
  - override /algo: rpg
algo:
  step: paper          # the paper's projected gradient step (Alg. 1), not rpg's default pmd
env:
  n_states: 12
  n_actions: 6
  reward: paper        # the paper's reward; scripts/reproduce.py also runs env.reward=random
  seed: ${seed}        # one Garnet instance per seed
iterations: 1000
log_every: 5
save_policies: true    # policies.npz for the paper's Alg. 5 estimate of J
progress: false
threads: 1
hydra:
  sweep:
    subdir: ${algo.name}_R${R}_s${seed}
  sweeper:
    params:
      algo: rpg,pg
      R: 0.0,0.1,0.15,0.25
      seed: range(0,10)
