# Top-level config: python train.py env=garnet R=0.15  (see README "Configuration").
# Every value lives in these YAML files (src/robust_ac/config.py holds only the key types).
# The model group (policy and critic classes) is chosen by each algo file; env files state
# the discount and the network sizes; override any of them on the command line.
defaults:
  - env: garnet
  - algo: default/${env}   # each env's default algorithm (configs/algo/default/<env>.yaml); algo=<name> overrides
  - _self_

seed: 0             # seeds python, numpy, torch and the env's generator; same seed and config: bit-identical runs
R: 0.15             # uncertainty radius the policy is EVALUATED at (worst-case J)
sigma: inf          # soft-min temperature of the smoothed methods (srpg, srac); inf = hard min
gamma: ${env.gamma} # the env's discount (garnet/toy-text 0.9: the paper does not state one; classic control 0.99)
iterations: null    # null: the algorithm's default budget (algo.iterations)
log_every: 10       # log (TensorBoard, metrics.csv) every this many iterations, and at the end; evaluations: eval.every
checkpoint_every: 0 # 0: checkpoint only at the end and on SIGINT/SIGTERM
threads: 1          # torch CPU threads
device: cpu         # cpu | cuda[:N]: where the actor-critic methods keep their networks and simulate
resume: null        # a run directory to continue: python train.py resume=outputs/...
progress: true      # a tqdm progress bar
save_policies: false # true: policies.npz, the policy at every log step (scripts/reproduce.py)
stop_at: null       # <metric>:<value>, e.g. eval/greedy_return_mean:475: stop at the first evaluation with metric >= value

eval:
  method: auto      # auto: exact where a tabular model exists, else mc | exact | mc
  episodes: 100     # nominal episodes for the undiscounted return (mc; also on tabular envs)
  rollouts: 16      # mc: discounted rollouts per start or candidate state
  starts: 256       # mc: start states s0 ~ rho
  candidates: 256   # mc: sampled candidate states for nature, besides the worst-state memory
  max_steps: 2000   # mc: cap on nominal episodes and discounted rollouts
  tail: 1.0e-6      # mc: discounted rollouts stop once (γ(1-R))^t <= tail (relative error <= tail)
  level: 0.95       # confidence level of the interval
  every: null       # iterations between evaluations (and at the end; a multiple of log_every); null: every log step where scoring is exact, every 10th log step with mc

hydra:
  # unique by default: a time stamp to the microsecond and a random suffix (${uid:}), so two
  # runs started together never share a directory; an explicit hydra.run.dir that already
  # holds a run is refused (exit 2) unless the command is a resume=
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}_${algo.name}_${env.name}_R${R}_s${seed}_${uid:}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}_${uid:}
    subdir: ${hydra.job.num}_${algo.name}_R${R}_s${seed}
  callbacks:
    failure_report:
      _target_: robust_ac.cli.FailureReport
  job:
    name: train
    chdir: false
