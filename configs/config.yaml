# Top-level config: python train.py env=garnet R=0.15  (see README "Configuration")
defaults:
  - config_schema
  - env: garnet
  - algo: robust_ac
  - model: default
  - _self_

seed: 0
R: 0.15             # uncertainty radius the policy is EVALUATED at (exact worst-case J)
sigma: inf          # soft-min temperature of the smoothed methods (srpg, srac); inf = hard min
gamma: 0.9          # the paper does not state its discount; 0.9 is this project's choice
iterations: null    # null: the algorithm's default budget (algo.iterations)
log_every: 10
checkpoint_every: 0 # 0: checkpoint only at the end and on SIGINT/SIGTERM
threads: 1          # torch CPU threads; 1 is fastest for small tabular solves
device: cpu
resume: null        # a run directory to continue: python train.py resume=outputs/...
progress: true
save_policies: false # true: policies.npz, the policy at every log step (scripts/reproduce.py)

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}_${env.name}_R${R}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${algo.name}_R${R}_s${seed}
  callbacks:
    failure_report:
      _target_: robust_ac.cli.FailureReport
  job:
    name: train
    chdir: false
