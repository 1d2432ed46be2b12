# @package _global_
# Figure 4: smoothed robust policy gradient (Alg. 2) on Garnet G(12,6), sigma in {1, 10, 100,
# inf}, R in {0.1, 0.15}. srpg at sigma=inf is exactly rpg (Alg. 1, the hard min).
# python train.py -m +experiment=fig4   (scripts/reproduce.py fig4 runs it and draws the figure)
# Every run is evaluated exactly at R with the hard min (the real robust objective). The
# algorithm is deterministic given the MDP, so the seeds vary the Garnet instance (env.seed).
defaults:
  - override /env: garnet
  - override /algo: srpg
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
    subdir: ${algo.name}_sigma${sigma}_R${R}_s${seed}
  sweeper:
    params:
      sigma: 1,10,100,inf
      R: 0.1,0.15
      seed: range(0,10)
