"""What ``robust-ac-train`` checks around Hydra's launch: Hydra's own errors in one line,
the jobs of a multirun validated before the first starts (``check_sweep``), the sweep's
failure report (``FailureReport``, the ``hydra.callbacks`` of ``configs/config.yaml``) and
the env-family warning of a gymnasium id (``family_warning``) and the warning of a horizon far
shorter than the env's episodes (``horizon_warning``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, NoReturn

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import MissingConfigException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict

from robust_ac.build import validate
from robust_ac.config import ConfigError
from robust_ac.paths import CONFIG_DIR
from robust_ac.run_dir import ERROR, holds_run

LAUNCHER_PACKAGES = {"joblib": "hydra-joblib-launcher", "ray": "hydra-ray-launcher",
                     "submitit_local": "hydra-submitit-launcher",
                     "submitit_slurm": "hydra-submitit-launcher",
                     "slurm": "hydra-submitit-launcher"}
BASIC_SWEEPER = f"{BasicSweeper.__module__}.{BasicSweeper.__name__}"


def verbose() -> bool:
    """Whether ``HYDRA_FULL_ERROR=1`` asks for tracebacks instead of one-line errors."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1"


def fail(message: str, code: int = 2) -> NoReturn:
    """``error: <message>`` on stderr and exit (status 2 unless told)."""
    print(f"error: {message}", file=sys.stderr, flush=True)
    sys.exit(code)


def override_key(override: str) -> str:
    """The key an override sets (``+a.b=1``: ``a.b``)."""
    return override.split("=", 1)[0].lstrip("+~")


def hydra_error(err: Exception) -> str:
    """Hydra's composition and override-parsing errors, in one line."""
    if isinstance(err, MissingConfigException) and err.options and err.missing_cfg_file:
        group, _, name = err.missing_cfg_file.rpartition("/")
        hint = ""
        if group == "hydra/launcher" and name in LAUNCHER_PACKAGES:
            hint = f" (install the plugin: pip install {LAUNCHER_PACKAGES[name]})"
        return (f"invalid config: {group}={name!r}; allowed: "
                f"{', '.join(sorted(err.options))}{hint}")
    text = " ".join(str(err).split("Config search path")[0].split())
    return f"invalid config: {text}"


def not_in_struct(err: Exception) -> str | None:
    """The key Hydra could not override (``Key 'x' is not in struct``), if that is it."""
    cause = str(err.__cause__ or "")
    if "not in struct" not in cause:
        return None
    return cause.split("full_key:", 1)[-1].split()[0] if "full_key:" in cause else "?"


def task_of(cfg: DictConfig) -> DictConfig:
    """``cfg`` without its ``hydra`` node (what the run gets)."""
    task = cfg.copy()
    with open_dict(task):
        task.pop("hydra", None)
    return task


# ----------------------------------------------------------------------------------------
# multiruns
# ----------------------------------------------------------------------------------------


def sweep_jobs(config: DictConfig) -> list[list[str]] | None:
    """The overrides of every job of a multirun, as Hydra's basic sweeper expands them from
    ``hydra.sweeper.params`` and the command line (``None`` under another sweeper, whose
    jobs are not known before it runs)."""
    sweeper = config.hydra.get("sweeper")
    if sweeper is None or sweeper.get("_target_") != BASIC_SWEEPER:
        return None
    params = sweeper.get("params") or {}
    task = OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
    assert isinstance(task, list)
    arguments = [f"{k}={v}" for k, v in params.items()] + [str(o) for o in task]
    parsed = OverridesParser.create().parse_overrides(arguments)
    return [list(job) for batch in BasicSweeper.split_arguments(parsed, None)
            for job in batch]


def check_sweep(config: DictConfig) -> None:
    """Validate the config of every job of a multirun before the first one starts: the
    first invalid one is a one-line error (exit 2) naming the job. Jobs that continue a run
    (``resume=``) are checked when they start; so are what only building a run shows (a
    model-based algorithm on an env without a model, a file that cannot be read)."""
    jobs = sweep_jobs(config)
    if not jobs or not GlobalHydra.instance().is_initialized():  # not inside Hydra's run
        return
    loader = GlobalHydra.instance().config_loader()
    for num, overrides in enumerate(jobs):
        try:
            task = task_of(loader.load_sweep_config(config, overrides))
            if task.get("resume") is None:
                validate(task)
        except ConfigError as err:
            if verbose():
                raise
            fail(f"{err} (in job {num} of the sweep's 0-{len(jobs) - 1}, before any job "
                 f"started: {' '.join(overrides)})")
        except Exception:  # composition: Hydra reports it as it launches
            return


class FailureReport(Callback):
    """A sweep refuses a sweep dir that already holds runs and validates every job's config
    before the first one starts (``check_sweep``); at its end it lists the jobs that wrote
    ``error.txt`` and exits non-zero."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(str(config.hydra.sweep.dir))
        if sweep.is_dir():
            taken = [p for p in (sweep, *sweep.iterdir()) if p.is_dir() and holds_run(p)]
            if taken:
                fail(f"hydra.sweep.dir={sweep} already holds runs ({taken[0].name}/...); "
                     "use another directory, or leave hydra.sweep.dir unset for a new one")
        check_sweep(config)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(config.hydra.sweep.dir)
        failed = sorted(sweep.rglob(ERROR))
        if failed:
            print(f"{len(failed)} job(s) failed:", file=sys.stderr)
            for path in failed:
                first = path.read_text().strip().splitlines()[-1:]
                print(f"  {path.parent}: {first[0] if first else ''}", file=sys.stderr)
            sys.exit(1)


# ----------------------------------------------------------------------------------------
# the env family of a gymnasium id
# ----------------------------------------------------------------------------------------


def env_files() -> dict[str, str]:
    """The gymnasium id of each env config file that names one (``CartPole-v1``: cartpole)."""
    files: dict[str, str] = {}
    for path in sorted(Path(CONFIG_DIR, "env").glob("*.yaml")):
        try:
            node = OmegaConf.load(path)
        except Exception:  # a file that does not load is composition's business
            continue
        name = node.get("name") if isinstance(node, DictConfig) else None
        if isinstance(name, str) and name not in ("???", "garnet", "npz"):
            files.setdefault(name, path.stem)
    return files


def family_warning(env: Any) -> str | None:
    """One line when an ``env=gym`` (discrete family) id has a Box action space, or an
    ``env=gym_box`` (box family) id a Discrete one: which env config to use instead."""
    family = env.get("family")
    if env.get("kind") != "gym" or family not in ("discrete", "box"):
        return None
    import gymnasium as gym

    from robust_ac.envs import ALIASES

    env_id = ALIASES.get(str(env.name).lower(), str(env.name))
    try:
        made = gym.make(env_id, **dict(env.get("kwargs") or {}))
        try:
            space = made.action_space
        finally:
            made.close()
    except Exception:  # building the run reports what is wrong with the id
        return None
    if family == "discrete" and isinstance(space, gym.spaces.Box):
        have, want, values = "a Box", "gym_box", "discrete-action"
    elif family == "box" and isinstance(space, gym.spaces.Discrete):
        have, want, values = "a Discrete", "gym", "continuous-action"
    else:
        return None
    port = env_files().get(env_id)
    also = f" (or env={port}, its own config)" if port else ""
    return (f"warning: {env.name} has {have} action space, but env.family={family} holds "
            f"the {values} family's values; use env={want} env.name={env.name}{also}")


# warn when the env's time limit is more than this many equivalent horizons 1/(1-γ(1-R))
HORIZON_FACTOR = 20


def horizon_warning(cfg: Any) -> str | None:
    """One line when the run's equivalent horizon ``1/(1-γ(1-R))`` is more than
    ``HORIZON_FACTOR`` times shorter than the env's episodes (its time limit:
    ``env.max_episode_steps``, else gymnasium's), on the envs without a tabular model (a
    tabular model's exact evaluation has no time limit): the worst-case J then barely sees
    what happens after the first few steps (docs/guides/choosing_R.md)."""
    env = cfg.env
    if env.get("family") == "tabular" or env.get("kind") in ("garnet", "npz", "toy_text"):
        return None
    limit = env.get("max_episode_steps")
    if limit is None:
        import gymnasium as gym

        from robust_ac.envs import ALIASES

        env_id = ALIASES.get(str(env.name).lower(), str(env.name))
        try:
            limit = gym.spec(env_id.rpartition(":")[2]).max_episode_steps
        except Exception:  # building the run reports what is wrong with the id
            return None
    gamma, R = float(cfg.gamma), float(cfg.R)
    if not limit or gamma * (1.0 - R) >= 1.0:
        return None
    horizon = 1.0 / (1.0 - gamma * (1.0 - R))
    if limit <= HORIZON_FACTOR * horizon:
        return None
    longest = 1.0 / (1.0 - gamma * 0.99)  # R = 0.01
    return (f"warning: R={R:g} at gamma={gamma:g} gives an equivalent horizon "
            f"1/(1-gamma(1-R)) of {horizon:.3g} steps, {limit / horizon:.0f}x shorter than "
            f"{env.name}'s {int(limit)}-step episodes: its worst-case J barely sees rewards "
            f"past that horizon; a smaller R plans further (R=0.01: {longest:.3g} steps; "
            "docs/guides/choosing_R.md)")
