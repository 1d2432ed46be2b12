# Top-level config: python train.py env=garnet R=0.15  (keys: docs/reference/configuration.md).
# Every value lives in these YAML files (src/robust_ac/config.py holds only the key types).
# An env file says what the env is; each algo file chooses its model (policy and critic
# classes) and holds its values per env family; override any of them on the command line.
defaults:
  - _self_                # first: these are the defaults the env, algo and eval files override (R: the env family's)
  - env: garnet
  - algo: default/${env}   # each env's default algorithm (configs/algo/default/<env>.yaml); algo=<name> overrides
  - optional eval: ${env}  # an env's own evaluation settings where it has them (configs/eval/<env>.yaml: the slow path's)

seed: 0              # the run's seed for python, numpy, torch and the env's generator (same seed and config: bit-identical runs)
R: 0.15              # the uncertainty radius the policy is evaluated at (its worst-case J); each env family sets its own (configs/env/family/<family>.yaml: 0.15 tabular, 0.01 discrete and box)
sigma: inf           # the soft-min temperature of the smoothed methods srpg and srac (inf: the hard min)
gamma: ${env.gamma}  # the discount, by default the env's own (0.9 on the paper's envs, 0.99 on classic control)
iterations: null     # the run's budget in iterations (null: the algorithm's default, algo.iterations)
log_every: 10        # the iterations between log steps (TensorBoard, metrics.csv), and the last one
checkpoint_every: 0  # the iterations between checkpoints (0: only at the end and on SIGINT/SIGTERM)
threads: 1           # the number of torch CPU threads
device: cpu          # where the actor-critic methods keep their networks and simulate: cpu or cuda[:N]
resume: null         # a run directory to continue (python train.py resume=outputs/...)
progress: true       # whether a tqdm progress bar is shown
save_policies: false # whether policies.npz keeps the policy at every log step (scripts/reproduce.py draws the paper's curves from it)
stop_at: null        # <metric>:<value> stops the run at the first evaluation whose metric reaches the value (e.g. eval/greedy_return_mean:475)

eval:
  method: auto       # how runs are scored: auto (exact where a tabular model exists, else mc), exact or mc
  episodes: 100      # the nominal episodes whose undiscounted return is reported
  rollouts: 16       # mc: the discounted rollouts per start or candidate state
  starts: 256        # mc: the start states drawn from rho (a short run uses fewer: an evaluation simulates at most as many env steps as trained so far, docs/guides/runs.md)
  candidates: 256    # mc: the candidate states sampled for nature besides the worst-state memory
  max_steps: 2000    # mc: the cap on the steps of nominal episodes and discounted rollouts
  tail: 1.0e-6       # mc: discounted rollouts stop once (γ(1-R))^t <= tail, the relative error they leave
  level: 0.95        # the confidence level of the interval
  every: null        # the iterations between evaluations, a multiple of log_every, and the last one (null: every log step where scoring is exact, every 10th with mc)

hydra:
  # unique by default: a time stamp to the microsecond and a random suffix (${uid:}), so two
  # runs started together never share a directory; an explicit hydra.run.dir that already
  # holds a run is refused (exit 2) unless the command is a resume=; ${safe_name:} turns every
  # character of the name outside [A-Za-z0-9._=,+-] (the : of env.name=module:EnvId) into _
  run:
    dir: outputs/${now:%Y-%m-%d}/${safe_name:${now:%H-%M-%S.%f}_${algo.name}_${env.name}_R${R}_s${seed}}_${uid:}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}_${uid:}
    subdir: ${safe_name:${hydra.job.num}_${algo.name}_R${R}_s${seed}}
  callbacks:
    failure_report:
      _target_: robust_ac.tools.launch.FailureReport
  job:
    name: train
    chdir: false
