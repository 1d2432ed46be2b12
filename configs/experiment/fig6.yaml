# @package _global_
# Figure 6: robust actor-critic (Alg. 4) vs RARL (Pinto et al. 2017, paper §7.4) on Taxi,
# R in {0.1, 0.15}. The default model for both: MLP policy (15) and MLP critic (20) over
# one-hot states (the paper: "neural function approximation"), with the tabular family's
# default steps (the mirror actor step); RARL's adversary picks the next state with
# probability R. Both are evaluated exactly at R; the seeds are training seeds.
# python train.py -m +experiment=fig6   (scripts/reproduce.py fig6 runs it and draws the figure)
defaults:
  - override /env: taxi
  - override /algo: robust_ac
  - override /model: mlp   # with Alg. 4's gradient step this critic left both methods on the "never pick up" plateau (docs/results.md); the mirror step leaves it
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
      algo: robust_ac,rarl
      R: 0.1,0.15
      seed: range(0,3)
