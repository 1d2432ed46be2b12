# @package _global_
# Figure 3: robust vs non-robust policy gradient on Taxi (gymnasium Taxi-v4), R in {0.1, 0.15}.
# python train.py -m +experiment=fig3   (scripts/reproduce.py fig3 runs it and draws the figure)
# Exact robust policy gradient (Alg. 1, direct policy) vs vanilla PG. Both are deterministic
# on the one Taxi MDP, so one seed suffices (more seeds would repeat the same run).
defaults:
  - override /env: taxi
  - override /algo: rpg
algo:
  step: paper          # the paper's projected gradient step (Alg. 1), not rpg's default pmd
iterations: 1000
log_every: 10
save_policies: true    # policies.npz for the paper's Alg. 5 estimate of J
progress: false
threads: 1
hydra:
  sweep:
    subdir: ${algo.name}_R${R}_s${seed}
  sweeper:
    params:
      algo: rpg,pg
      R: 0.1,0.15
      seed: "0"
