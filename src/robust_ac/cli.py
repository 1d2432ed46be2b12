"""The Hydra entry point (``train.py``, console script ``robust-ac-train``).

Before Hydra starts a single run, ``main`` composes and validates its command line
(``preflight``), estimates the memory and disk it needs (``footprint``), resolves its run
directory (unique by default: ``hydra.run.dir`` holds a time stamp to the microsecond and a
random ``${uid:}`` suffix), refuses one that already holds a run (unless it is a
``resume=``), claims it with a lock file, checks that it is writable and hands it to Hydra.
Every failure is one line on stderr and exit status 2 (``HYDRA_FULL_ERROR=1`` for the
traceback), with no run directory left behind. The first Ctrl-C finishes the iteration and
checkpoints (exit 130); a second one stops at once (one line, exit 130). A finished run
prints its run dir and headline numbers.

In a multirun (any launcher: basic, joblib, submitit, ray) a failing job writes ``error.txt``
into its run dir and the sweep goes on; the sweep exits non-zero at the end, listing the
failures (``FailureReport``).
"""

from __future__ import annotations

import errno
import json
import logging
import os
import secrets
import shutil
import signal
import socket
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import hydra
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import MissingConfigException
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from robust_ac.build import validate
from robust_ac.checkpoint import CHECKPOINT, RUN_KEYS, load_checkpoint
from robust_ac.config import ConfigError
from robust_ac.trainer import (
    SUMMARY,
    NonFiniteError,
    StoppedAtOnce,
    TrainingInterrupted,
    load_run_config,
)
from robust_ac.trainer import train as run_training

log = logging.getLogger("robust_ac")


def _config_dir() -> str:
    """``configs/`` of a source checkout (editable install), else the copy in the wheel."""
    checkout = Path(__file__).resolve().parents[2] / "configs"
    if (checkout / "config.yaml").exists():
        return str(checkout)
    return str(Path(__file__).resolve().parent / "conf")


CONFIG_DIR = _config_dir()
ERROR_FILE = "error.txt"
RUN_FILES = ("config.yaml", "metrics.csv", CHECKPOINT, SUMMARY)  # a dir with one holds a run
LOCK = ".lock"  # "<host> <pid>" of the process writing the run dir, removed when it ends
HYDRA_FILES = {".hydra", "train.log", "main.log", LOCK}
STOPPED = "stopped at once, no checkpoint written"
LAUNCHER_PACKAGES = {"joblib": "hydra-joblib-launcher", "ray": "hydra-ray-launcher",
                     "submitit_local": "hydra-submitit-launcher",
                     "submitit_slurm": "hydra-submitit-launcher",
                     "slurm": "hydra-submitit-launcher"}
WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                errno.EFBIG, errno.ENOTDIR, errno.EEXIST, errno.ENOENT, errno.EIO}
TORCH_WRITE_ERRORS = ("iostream error", "unexpected pos", "PytorchStreamWriter",
                      "file write failed")  # torch.save's C++ writer on a failed write

# ${uid:}: a random suffix, the same everywhere in one composed config (Hydra copies the
# resolver cache into every job of a sweep, so the sweep dir is one dir)
OmegaConf.register_new_resolver("uid", lambda: secrets.token_hex(2), use_cache=True,
                                replace=True)


class RunDirError(ConfigError):
    """The run directory holds another run, is in use or cannot be written."""


def _verbose() -> bool:
    return os.environ.get("HYDRA_FULL_ERROR") == "1"


def _to_log_file(message: str) -> None:
    """``message`` into the run's log file (Hydra's ``train.log``) alone: it went to stderr."""
    record = log.makeRecord(log.name, logging.WARNING, __file__, 0, message, (), None)
    for logger in (log, logging.getLogger()):
        for handler in logger.handlers:
            if isinstance(handler, logging.FileHandler):
                handler.handle(record)


def _signal_code(err: BaseException) -> int:
    """The exit status of a run a signal stopped: 128 + the signal (SIGINT 130, SIGTERM 143)."""
    return 128 + int(getattr(err, "signum", signal.SIGINT))


def _fail(message: str, code: int = 2) -> NoReturn:
    print(f"error: {message}", file=sys.stderr, flush=True)
    sys.exit(code)


# ----------------------------------------------------------------------------------------
# memory and disk
# ----------------------------------------------------------------------------------------

_MiB, _GiB = 1024**2, 1024**3
BASE_BYTES = 270 * _MiB  # a small run's peak RSS: python, torch, gymnasium, tensorboard
P_COPIES = 6  # peak RSS ~ BASE + 6 dense P + 2 n x n (measured at G(1000,6), G(2000,6))
WARN_BYTES = 2 * _GiB  # warn above this or above half of MemAvailable


@dataclass(frozen=True)
class Footprint:
    """What a run needs, estimated before anything is built."""

    memory: int  # peak resident bytes
    disk: int  # bytes written into the run dir
    what: str  # the model it was estimated from ("" when there is nothing large)


def _size(n: float) -> str:
    return f"{n / _GiB:.1f} GB" if n >= _GiB / 10 else f"{n / _MiB:.0f} MB"


def footprint(cfg: Any) -> Footprint:
    """Memory and disk of a run: a Garnet keeps its dense ``P`` (n·A·n float64) in about
    ``P_COPIES`` copies (model, simulator, evaluator, mdp.npz) plus the solver's n×n
    matrices; every other env is small."""
    env = cfg.env
    if env.get("kind") != "garnet":
        return Footprint(BASE_BYTES, 16 * _MiB, "")
    n, A = int(env.n_states), int(env.n_actions)
    dense = 8 * n * A * n
    memory = BASE_BYTES + P_COPIES * dense + 2 * 8 * n * n
    return Footprint(memory, dense + 16 * _MiB,
                     f"Garnet G({n},{A}): dense P {_size(dense)}, kept in ~{P_COPIES} copies, "
                     f"plus the solver's {n}x{n}")


def mem_available() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes (``None`` where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(cfg: Any) -> None:
    """Refuse a run whose estimated memory exceeds ``MemAvailable`` (a ``ConfigError``);
    warn on stderr above ``WARN_BYTES`` or half of it (set ``ROBUST_AC_MEMORY_WARN_GB`` to
    move the threshold, ``ROBUST_AC_SKIP_MEMORY_CHECK=1`` to run anyway)."""
    need = footprint(cfg)
    available = mem_available()
    if os.environ.get("ROBUST_AC_SKIP_MEMORY_CHECK") != "1" and available is not None \
            and need.memory > available:
        raise ConfigError(
            f"invalid config: env.n_states={cfg.env.n_states}, env.n_actions="
            f"{cfg.env.n_actions} needs about {_size(need.memory)} of memory ({need.what}); "
            f"allowed: at most the {_size(available)} available here (MemAvailable; "
            "ROBUST_AC_SKIP_MEMORY_CHECK=1 runs anyway)")
    warn = float(os.environ.get("ROBUST_AC_MEMORY_WARN_GB", WARN_BYTES / _GiB)) * _GiB
    if available is not None:
        warn = min(warn, available / 2)
    if need.memory > warn:
        detail = f" ({need.what}); building it takes a while" if need.what else ""
        print(f"warning: this run needs about {_size(need.memory)} of memory{detail}"
              + (f"; {_size(available)} available" if available is not None else ""),
              file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------------------
# run directories
# ----------------------------------------------------------------------------------------


def holds_run(out_dir: Path) -> list[str]:
    """The run files (config.yaml, metrics.csv, checkpoint.pt, summary.json) in ``out_dir``."""
    return [name for name in RUN_FILES if (out_dir / name).exists()]


def _lock_owner(out_dir: Path) -> str | None:
    """``"<host> <pid>"`` of the live process holding ``out_dir``'s lock, else ``None``."""
    try:
        owner = (out_dir / LOCK).read_text().strip()
        host, pid = owner.split()
    except (OSError, ValueError):
        return None
    if host == socket.gethostname():
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return None  # a stale lock: that process is gone
        except (PermissionError, ValueError):
            pass
    return owner


def _mine(out_dir: Path) -> bool:
    return _lock_owner(out_dir) == f"{socket.gethostname()} {os.getpid()}"


def _reason(err: OSError) -> str:
    """An OS error in a few words, naming the path where it is not the run dir itself."""
    if isinstance(err, FileExistsError):
        return "a file of that name exists"
    if isinstance(err, NotADirectoryError) and err.filename:
        files = [p for p in Path(err.filename).parents if p.exists() and not p.is_dir()]
        return f"{files[0] if files else 'a part of the path'} is a file, not a directory"
    return f"{err.strerror or err}: {err.filename}" if err.filename else str(err.strerror or err)


def claim(out_dir: Path, need: int = 0) -> None:
    """Create ``out_dir`` and its lock file (``RunDirError`` when another live process
    holds it, when it cannot be written, or when its file system has less than ``need``
    bytes free)."""
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                fd = os.open(out_dir / LOCK, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                break
            except FileExistsError:
                owner = _lock_owner(out_dir)
                if owner is not None:
                    host, _, pid = owner.partition(" ")
                    raise RunDirError(f"{out_dir} is in use by another run (pid {pid} on "
                                      f"{host}); wait for it or choose another "
                                      "hydra.run.dir") from None
                (out_dir / LOCK).unlink(missing_ok=True)  # stale
        with os.fdopen(fd, "w") as f:
            f.write(f"{socket.gethostname()} {os.getpid()}\n")
        stat = os.statvfs(out_dir)
    except OSError as err:
        raise RunDirError(f"cannot write the run directory {out_dir} ({_reason(err)}); "
                          "choose another with hydra.run.dir=...") from err
    free = stat.f_bavail * stat.f_frsize
    if free < need:
        release(out_dir)
        if created:
            shutil.rmtree(out_dir, ignore_errors=True)
        raise RunDirError(f"cannot write the run directory {out_dir} (its file system has "
                          f"{_size(free)} free, this run writes about {_size(need)}); free "
                          "some space or choose another with hydra.run.dir=...")


def release(out_dir: Path) -> None:
    """Remove ``out_dir``'s lock if this process holds it."""
    if _mine(out_dir):
        (out_dir / LOCK).unlink(missing_ok=True)


def _remove_if_not_a_result(out_dir: Path) -> None:
    """Delete a run dir that holds no training output (only Hydra's own files)."""
    if not out_dir.is_dir() or (out_dir / SUMMARY).exists():
        return
    ours = {p.name for p in out_dir.iterdir()} - HYDRA_FILES
    if not ours:
        shutil.rmtree(out_dir, ignore_errors=True)


def _checkpoint_note(out_dir: Path) -> str:
    """Where the last good checkpoint of a failed run is, or that there is none."""
    path = out_dir / CHECKPOINT
    if not path.exists():
        return f"no checkpoint was written (set checkpoint_every to keep one); logs in {out_dir}"
    return f"the last good checkpoint is kept in {path} (resume with: resume={out_dir})"


# ----------------------------------------------------------------------------------------
# what happened
# ----------------------------------------------------------------------------------------

HEADLINE = ("worst_case_J", "worst_case_J_ci", "normalized_score", "relative_gap",
            "greedy_relative_gap", "nominal_return_mean")


def _number(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    return str(value)


def duration(seconds: float) -> str:
    """A duration as a person reads it: ``8.3 s``, ``19 min 25 s``, ``1 h 02 min``."""
    if seconds < 59.95:
        return f"{seconds:.2g} s" if seconds < 9.95 else f"{seconds:.1f} s"
    if seconds < 3600 - 0.5:
        minutes, secs = divmod(round(seconds), 60)
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(round(seconds / 60), 60)
    return f"{hours} h {minutes:02d} min"


def summary_block(title: str, out_dir: Path, summary: dict[str, Any]) -> str:
    """The readable end-of-run block: where the run is, what it was, how long it took
    (``elapsed``: the whole run, set-up and the first evaluation included; ``training loop``:
    the iterations alone, ``wall_s``), its headline numbers."""
    rows = [("run dir", str(out_dir))]
    rows += [(k, _number(summary[k])) for k in ("algo", "env", "R", "seed", "iterations")
             if k in summary]
    stopped = summary.get("stopped_at_target")
    if isinstance(stopped, dict):
        rows.append(("stopped at target",
                     f"{stopped['metric']} = {_number(stopped['value'])} >= "
                     f"{_number(stopped['target'])} at iteration {stopped['iteration']} "
                     f"(of {stopped['budget']})"))
    if "elapsed_s" in summary:
        rows.append(("elapsed", duration(float(summary["elapsed_s"]))))
    if "wall_s" in summary:
        rows.append(("training loop", duration(float(summary["wall_s"]))))
    rows += [(k, _number(summary[k])) for k in HEADLINE if k in summary]
    width = max(len(k) for k, _ in rows)
    return "\n".join([title, *(f"  {k:<{width}}  {v}" for k, v in rows)])


# ----------------------------------------------------------------------------------------
# the Hydra task
# ----------------------------------------------------------------------------------------


def _resumed(cfg: DictConfig, hc: Any, out_dir: Path) -> tuple[DictConfig, Path]:
    """The saved config of the run ``cfg.resume`` names, and that run's directory."""
    resume_dir = Path(hydra.utils.to_absolute_path(str(cfg.resume)))
    if out_dir.resolve() != resume_dir.resolve():  # Hydra made a dir of its own: drop it
        _remove_if_not_a_result(out_dir)
    saved = load_run_config(resume_dir)  # a ConfigError when it is no run dir
    ignored = [o for o in hc.overrides.task
               if o.split("=", 1)[0].lstrip("+~") not in ("resume", "progress")]
    if ignored:
        print(f"warning: resume continues {resume_dir} with its saved config.yaml; "
              f"ignoring {' '.join(ignored)}", file=sys.stderr)
    saved.resume = str(resume_dir)
    saved.progress = cfg.progress
    return saved, resume_dir


def _env_files() -> dict[str, str]:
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
    port = _env_files().get(env_id)
    also = f" (or env={port}, its own config)" if port else ""
    return (f"warning: {env.name} has {have} action space, but env.family={family} holds "
            f"the {values} family's values; use env={want} env.name={env.name}{also}")


def _write_error(err: BaseException, out_dir: Path, text: str) -> None:
    """A failed job of a sweep: ``error.txt`` in its dir (the sweep goes on)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / ERROR_FILE).write_text(text)
    except OSError:
        pass
    log.error("%s", err)


def _write_failure(err: BaseException, out_dir: Path) -> str | None:
    """Why writing into the run dir failed, if ``err`` is such a failure."""
    if isinstance(err, OSError) and err.errno in WRITE_ERRNOS:
        return _reason(err)
    if isinstance(err, RuntimeError) and any(m in str(err) for m in TORCH_WRITE_ERRORS):
        try:
            stat = os.statvfs(out_dir)
            free = f"; {_size(stat.f_bavail * stat.f_frsize)} free"
        except OSError:
            free = ""
        return f"torch.save failed: {str(err).splitlines()[0]}{free}"
    return None


def run(cfg: DictConfig) -> dict[str, Any] | None:  # noqa: C901 (one handler per outcome)
    """Train one config in Hydra's output dir; turn known failures into clear exits."""
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    multirun = hc.mode == RunMode.MULTIRUN
    claimed = False
    try:
        if cfg.resume is not None:
            cfg, out_dir = _resumed(cfg, hc, out_dir)
        if not _mine(out_dir):  # a sweep's job (main claims a single run's dir)
            found = [] if cfg.resume is not None else holds_run(out_dir)
            if found:
                raise RunDirError(f"{out_dir} already holds a run ({', '.join(found)})")
            check_memory(cfg)
            claim(out_dir, footprint(cfg).disk)
            claimed = True
        if cfg.resume is not None and (out_dir / SUMMARY).exists():
            summary = json.loads((out_dir / SUMMARY).read_text())
            print(summary_block("run already finished: nothing to resume", out_dir, summary))
            return summary
        if cfg.resume is None:
            warning = family_warning(cfg.env)
            if warning:
                print(warning, file=sys.stderr, flush=True)
        summary = run_training(cfg, out_dir)
    except ConfigError as err:
        if cfg.resume is None:
            _remove_if_not_a_result(out_dir)
        if multirun:
            _write_error(err, out_dir, str(err))
            return None
        if _verbose():
            raise
        _fail(str(err))
    except TrainingInterrupted as err:
        print(f"interrupted: {err}", file=sys.stderr, flush=True)
        _to_log_file(f"interrupted: {err}")
        sys.exit(_signal_code(err))
    except KeyboardInterrupt as err:  # a second signal, or one before the training loop
        if cfg.resume is None:
            _remove_if_not_a_result(out_dir)
        kept = out_dir / CHECKPOINT
        message = STOPPED + (f"; the previous one is kept in {kept}" if kept.exists() else "")
        print(message, file=sys.stderr, flush=True)
        _to_log_file(message)
        sys.exit(_signal_code(err))
    except Exception as err:  # a failed job must not take the sweep down
        if multirun:
            _write_error(err, out_dir, traceback.format_exc())
            log.error("job %s failed: %s", hc.job.num, err)
            return None
        if _verbose():
            raise
        if isinstance(err, NonFiniteError):
            _fail(f"{err}; {_checkpoint_note(out_dir)}", 1)
        why = _write_failure(err, out_dir)
        if why is None:
            raise
        _fail(f"cannot write the run directory {out_dir} ({why}); {_checkpoint_note(out_dir)}")
    finally:
        if claimed:
            release(out_dir)
    log.info("%s", summary_block("run finished", out_dir, summary))
    return summary


BASIC_SWEEPER = f"{BasicSweeper.__module__}.{BasicSweeper.__name__}"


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
            task = _task(loader.load_sweep_config(config, overrides))
            if task.get("resume") is None:
                validate(task)
        except ConfigError as err:
            if _verbose():
                raise
            _fail(f"{err} (in job {num} of the sweep's 0-{len(jobs) - 1}, before any job "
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
                _fail(f"hydra.sweep.dir={sweep} already holds runs ({taken[0].name}/...); "
                      "use another directory, or leave hydra.sweep.dir unset for a new one")
        check_sweep(config)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(config.hydra.sweep.dir)
        failed = sorted(sweep.rglob(ERROR_FILE))
        if failed:
            print(f"{len(failed)} job(s) failed:", file=sys.stderr)
            for path in failed:
                first = path.read_text().strip().splitlines()[-1:]
                print(f"  {path.parent}: {first[0] if first else ''}", file=sys.stderr)
            sys.exit(1)


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="config")
def _hydra_main(cfg: DictConfig) -> None:
    run(cfg)


# ----------------------------------------------------------------------------------------
# before Hydra starts
# ----------------------------------------------------------------------------------------


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _hydra_error(err: Exception) -> str:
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


def _not_in_struct(err: Exception) -> str | None:
    """The key Hydra could not override (``Key 'x' is not in struct``), if that is it."""
    cause = str(err.__cause__ or "")
    if "not in struct" not in cause:
        return None
    return cause.split("full_key:", 1)[-1].split()[0] if "full_key:" in cause else "?"


def compose(args: list[str]) -> DictConfig:
    """The config of ``python train.py <args>``, the ``hydra`` node included; a key that is
    not in the config is added with ``+`` so that ``validate`` names what is allowed."""
    overrides = list(args)
    for _ in range(len(overrides) + 1):
        try:
            with hydra.initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
                return hydra.compose("config", overrides=overrides, return_hydra_config=True)
        except ConfigError:
            raise
        except Exception as err:
            key = _not_in_struct(err)
            at = [i for i, o in enumerate(overrides)
                  if key and not key.startswith("hydra.") and not o.startswith(("+", "~"))
                  and _key(o) == key]
            if not at:
                if key is not None:
                    raise ConfigError(f"invalid config: {key} is not a key of this config; "
                                      "allowed: the keys that --cfg job prints for the same "
                                      "command line") from err
                raise ConfigError(_hydra_error(err)) from err
            overrides[at[0]] = "+" + overrides[at[0]]
    raise ConfigError("invalid config: the command line does not compose")


def _task(cfg: DictConfig) -> DictConfig:
    """``cfg`` without its ``hydra`` node (what the run gets)."""
    task = cfg.copy()
    with open_dict(task):
        task.pop("hydra", None)
    return task


def preflight(args: list[str]) -> str | None:
    """Compose and validate a single run's command line before Hydra starts it: the one-line
    error, or ``None`` when it is valid. Multiruns and Hydra's own flags are left to Hydra."""
    if any(a.startswith("-") for a in args):
        return None
    try:
        task = _task(compose(args))
        if task.get("resume") is None:
            validate(task)
    except ConfigError as err:
        return str(err)
    return None


def _quoted(path: Path) -> str:
    text = str(path)
    quote = "'" if "'" not in text else '"'
    return f"{quote}{text}{quote}"


def _plan_resume(task: DictConfig) -> Path:
    """Checks before resuming: the run exists, is not finished (then it says so and exits
    0), its checkpoint is readable; returns its directory (claimed)."""
    resume_dir = Path(str(task.resume)).expanduser().absolute()
    owner = _lock_owner(resume_dir)
    if owner is not None and not (resume_dir / CHECKPOINT).exists():
        host, _, pid = owner.partition(" ")
        raise RunDirError(f"resume={str(task.resume)!r}: {resume_dir} is in use by a run in "
                          f"progress (pid {pid} on {host}) that has written no checkpoint "
                          "yet; wait for it to finish, or stop it (Ctrl-C writes a "
                          "checkpoint) and resume it then")
    saved = load_run_config(resume_dir)
    if (resume_dir / SUMMARY).exists():
        summary = json.loads((resume_dir / SUMMARY).read_text())
        print(summary_block("run already finished: nothing to resume (summary.json kept)",
                            resume_dir, summary), flush=True)
        sys.exit(0)
    try:
        state = load_checkpoint(resume_dir / CHECKPOINT, RUN_KEYS)
    except FileNotFoundError:
        raise ConfigError(f"invalid config: resume={str(task.resume)!r}; allowed: a run "
                          f"directory holding {CHECKPOINT} (this run wrote none)") from None
    check_memory(saved)
    claim(resume_dir)
    total = saved.iterations if saved.iterations is not None else saved.algo.iterations
    print(f"resuming from iteration {state['iteration']} of {total} in {resume_dir}",
          flush=True)
    return resume_dir


def _plan(args: list[str]) -> tuple[Path, list[str]]:
    """Validate a single run's command line and claim its run dir: the dir (to release
    afterwards) and the extra Hydra overrides that make Hydra use it."""
    cfg = compose(args)
    task = _task(cfg)
    if task.get("resume") is not None:
        resume_dir = _plan_resume(task)
        return resume_dir, [f"hydra.run.dir={_quoted(resume_dir)}", "hydra.output_subdir=null"]
    validate(task)
    out_dir = Path(str(OmegaConf.select(cfg, "hydra.run.dir")))
    found = holds_run(out_dir)
    if found:
        raise RunDirError(f"hydra.run.dir={out_dir} already holds a run ({', '.join(found)}); "
                          "use another directory (leave hydra.run.dir unset for a new one), "
                          f"or continue it with resume={out_dir}")
    check_memory(task)
    claim(out_dir, footprint(task).disk)
    return out_dir, [f"hydra.run.dir={_quoted(out_dir)}"]


def shown_overrides(args: list[str]) -> list[str] | None:
    """The overrides of a ``--cfg job`` (or ``--cfg all``) command line, which is validated
    as the run would be and printed resolved (``--resolve`` added); ``None`` for any other
    command line."""
    rest: list[str] = []
    show = False
    i = 0
    while i < len(args):
        arg = args[i]
        if arg in ("--cfg", "-c") and i + 1 < len(args):
            show, i = args[i + 1] in ("job", "all"), i + 2
        elif arg.startswith("--cfg="):
            show, i = arg.split("=", 1)[1] in ("job", "all"), i + 1
        elif arg in ("--package", "-p") and i + 1 < len(args):
            i += 2
        elif arg == "--resolve":
            i += 1
        else:
            rest.append(arg)
            i += 1
    if not show or any(a.startswith("-") for a in rest):
        return None
    return rest


def _check_shown(args: list[str]) -> None:
    """``--cfg job``: the one-line error (exit 2) a run of the same overrides would give."""
    try:
        task = _task(compose(args))
        if task.get("resume") is None:
            validate(task)
    except ConfigError as err:
        if _verbose():
            raise
        _fail(str(err))


def main() -> None:
    """``python train.py [overrides]``: a failure is one line and exit status 2."""
    args = sys.argv[1:]
    out_dir: Path | None = None

    def terminated(signum: int, _frame: object) -> None:  # the training loop has its own
        raise StoppedAtOnce(signum)

    try:
        signal.signal(signal.SIGTERM, terminated)
    except ValueError:  # not the main thread
        pass
    try:
        shown = shown_overrides(args)
        if shown is not None:
            _check_shown(shown)
            if "--resolve" not in args:  # the values per env family are interpolations:
                sys.argv.append("--resolve")  # print what they resolve to
        elif not _verbose() and not any(a.startswith("-") for a in args):
            try:
                out_dir, extra = _plan(args)
            except ConfigError as err:
                _fail(str(err))
            keep = [a for a in args if _key(a) not in ("hydra.run.dir", "hydra.output_subdir")]
            sys.argv = [sys.argv[0], *keep, *extra]
        _hydra_main()
    except KeyboardInterrupt as err:  # Ctrl-C (or SIGTERM) before the run started
        print(STOPPED, file=sys.stderr, flush=True)
        sys.exit(_signal_code(err))
    finally:
        if out_dir is not None:
            release(out_dir)
            _remove_if_not_a_result(out_dir)


if __name__ == "__main__":
    main()
