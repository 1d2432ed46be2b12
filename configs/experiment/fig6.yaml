# @package _global_
# Figure 6: robust actor-critic (Alg. 4) vs RARL (Pinto et al. 2017, paper §7.4) on Taxi,
# R in {0.1, 0.15}. MLP policy (15) and a Q-table critic for both (model=mlp_tabular); RARL's adversary picks the next
# state with probability R. Both are evaluated exactly at R; the seeds are training seeds.
# python train.py -m +experiment=fig6   (scripts/reproduce.py fig6 runs it and draws the figure)
defaults:
  - override /env: taxi
  - override /algo: robust_ac
  - override /model: mlp_tabular   # MLP actor, Q-table critic: with the MLP critic neither method leaves the "never pick up" plateau on Taxi
algo:
  # the paper's Alg. 4 actor and critic steps (the tabular family's defaults are newer)
  actor_step: gradient
  actor_steps: 1
  td_explore: 0.0
  critic_lr_schedule: constant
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
