"""What the study scripts (``scripts/study_*.py``, ``scripts/sb3_mujoco.py``,
``scripts/eval_gym.py``) share: a study is its job list, its text and a few calls of these.

- ``robust_ac.study.jobs``: a run's config and overrides, training a run unless it finished,
  results cached beside their spec, running jobs in a pool of processes;
- ``robust_ac.study.scoring``: gymnasium's own env, perturbation grids, the Monte-Carlo
  worst case (a run's own candidates or one shared set), a run's env steps;
- ``robust_ac.study.sb3``: the stable-baselines3 baselines (an optional extra, imported
  lazily): training, saving and loading, exporting a policy, scoring a model;
- ``robust_ac.study.tables``: markdown tables, medians and ranges over seeds.

It sits below the tools (it imports no ``robust_ac.tools`` module) and reads run directories
through ``robust_ac.run_dir`` only.
"""

from robust_ac.study.jobs import (
    QUICK_TRAIN,
    cached,
    compose_config,
    run_jobs,
    train_overrides,
    train_run,
)
from robust_ac.study.scoring import (
    GYM_SEED,
    Budget,
    env_steps,
    episode_returns,
    grid_factors,
    gym_eval,
    perturb_eval,
    perturb_means,
    score_run,
    shared_worst_case,
    worst_case,
)
from robust_ac.study.tables import (
    fmt,
    group_by,
    markdown_table,
    median,
    median_or_nan,
    median_range,
    value_at,
)

__all__ = ["GYM_SEED", "QUICK_TRAIN", "Budget", "cached", "compose_config", "env_steps",
           "episode_returns", "fmt", "grid_factors", "group_by", "gym_eval", "markdown_table",
           "median", "median_or_nan", "median_range", "perturb_eval", "perturb_means",
           "run_jobs", "score_run", "shared_worst_case", "train_overrides", "train_run",
           "value_at", "worst_case"]
