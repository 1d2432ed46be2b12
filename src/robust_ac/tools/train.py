"""The Hydra entry point (``train.py``, console script ``robust-ac-train``).

Before Hydra starts a single run, ``main`` composes and validates its command line
(``preflight``), estimates the memory and disk it needs (``robust_ac.footprint``), resolves
its run directory (unique by default: ``hydra.run.dir`` holds a time stamp to the microsecond
and a random ``${uid:}`` suffix), refuses one that already holds a run (unless it is a
``resume=``), claims it with a lock file (``robust_ac.run_dir.claim``), checks that it is
writable and hands it to Hydra. Every failure is one line on stderr and exit status 2
(``HYDRA_FULL_ERROR=1`` for the traceback), with no run directory left behind. The first
Ctrl-C finishes the iteration and checkpoints (exit 130); a second one stops at once (one
line, exit 130). A finished run prints its run dir and headline numbers.

In a multirun (any launcher: basic, joblib, submitit, ray) a failing job writes ``error.txt``
into its run dir and the sweep goes on; the sweep exits non-zero at the end, listing the
failures (``robust_ac.tools.launch.FailureReport``).
"""

from __future__ import annotations

import errno
import logging
import os
import signal
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from robust_ac.build import validate
from robust_ac.checkpoint import RUN_KEYS, load_checkpoint
from robust_ac.config import ConfigError
from robust_ac.footprint import check_memory, footprint, human_bytes
from robust_ac.paths import CONFIG_DIR
from robust_ac.run_dir import (
    CHECKPOINT,
    SUMMARY,
    RunDirError,
    checkpoint_note,
    claim,
    holds_lock,
    holds_run,
    lock_owner,
    os_error_reason,
    read_summary,
    release,
    remove_if_not_a_result,
    write_error,
)
from robust_ac.tools.launch import (
    fail,
    family_warning,
    horizon_warning,
    hydra_error,
    not_in_struct,
    override_key,
    task_of,
    verbose,
)
from robust_ac.tools.summary import summary_block
from robust_ac.trainer import NonFiniteError, StoppedAtOnce, TrainingInterrupted, load_run_config
from robust_ac.trainer import train as run_training

log = logging.getLogger("robust_ac")

STOPPED = "stopped at once, no checkpoint written"
WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                errno.EFBIG, errno.ENOTDIR, errno.EEXIST, errno.ENOENT, errno.EIO}
TORCH_WRITE_ERRORS = ("iostream error", "unexpected pos", "PytorchStreamWriter",
                      "file write failed")  # torch.save's C++ writer on a failed write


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


# ----------------------------------------------------------------------------------------
# the Hydra task
# ----------------------------------------------------------------------------------------


def _resumed(cfg: DictConfig, hc: Any, out_dir: Path) -> tuple[DictConfig, Path]:
    """The saved config of the run ``cfg.resume`` names, and that run's directory."""
    resume_dir = Path(hydra.utils.to_absolute_path(str(cfg.resume)))
    if out_dir.resolve() != resume_dir.resolve():  # Hydra made a dir of its own: drop it
        remove_if_not_a_result(out_dir)
    saved = load_run_config(resume_dir)  # a ConfigError when it is no run dir
    ignored = [o for o in hc.overrides.task
               if o.split("=", 1)[0].lstrip("+~") not in ("resume", "progress")]
    if ignored:
        print(f"warning: resume continues {resume_dir} with its saved config.yaml; "
              f"ignoring {' '.join(ignored)}", file=sys.stderr)
    saved.resume = str(resume_dir)
    saved.progress = cfg.progress
    return saved, resume_dir


def _write_error(err: BaseException, out_dir: Path, text: str) -> None:
    """A failed job of a sweep: ``error.txt`` in its dir (the sweep goes on)."""
    write_error(out_dir, text)
    log.error("%s", err)


def _write_failure(err: BaseException, out_dir: Path) -> str | None:
    """Why writing into the run dir failed, if ``err`` is such a failure."""
    if isinstance(err, OSError) and err.errno in WRITE_ERRNOS:
        return os_error_reason(err)
    if isinstance(err, RuntimeError) and any(m in str(err) for m in TORCH_WRITE_ERRORS):
        try:
            stat = os.statvfs(out_dir)
            free = f"; {human_bytes(stat.f_bavail * stat.f_frsize)} free"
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
        if not holds_lock(out_dir):  # a sweep's job (main claims a single run's dir)
            found = [] if cfg.resume is not None else holds_run(out_dir)
            if found:
                raise RunDirError(f"{out_dir} already holds a run ({', '.join(found)})")
            check_memory(cfg)
            claim(out_dir, footprint(cfg).disk)
            claimed = True
        if cfg.resume is not None and (out_dir / SUMMARY).exists():
            summary = read_summary(out_dir)
            print(summary_block("run already finished: nothing to resume", out_dir, summary))
            return summary
        if cfg.resume is None:
            for warning in (family_warning(cfg.env), horizon_warning(cfg)):
                if warning:
                    print(warning, file=sys.stderr, flush=True)
        summary = run_training(cfg, out_dir)
    except ConfigError as err:
        if cfg.resume is None:
            remove_if_not_a_result(out_dir)
        if multirun:
            _write_error(err, out_dir, str(err))
            return None
        if verbose():
            raise
        fail(str(err))
    except TrainingInterrupted as err:
        print(f"interrupted: {err}", file=sys.stderr, flush=True)
        _to_log_file(f"interrupted: {err}")
        sys.exit(_signal_code(err))
    except KeyboardInterrupt as err:  # a second signal, or one before the training loop
        if cfg.resume is None:
            remove_if_not_a_result(out_dir)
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
        if verbose():
            raise
        if isinstance(err, NonFiniteError):
            fail(f"{err}; {checkpoint_note(out_dir)}", 1)
        why = _write_failure(err, out_dir)
        if why is None:
            raise
        fail(f"cannot write the run directory {out_dir} ({why}); {checkpoint_note(out_dir)}")
    finally:
        if claimed:
            release(out_dir)
    log.info("%s", summary_block("run finished", out_dir, summary))
    return summary


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="config")
def _hydra_main(cfg: DictConfig) -> None:
    run(cfg)


# ----------------------------------------------------------------------------------------
# before Hydra starts
# ----------------------------------------------------------------------------------------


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
            key = not_in_struct(err)
            at = [i for i, o in enumerate(overrides)
                  if key and not key.startswith("hydra.") and not o.startswith(("+", "~"))
                  and override_key(o) == key]
            if not at:
                if key is not None:
                    raise ConfigError(f"invalid config: {key} is not a key of this config; "
                                      "allowed: the keys that --cfg job prints for the same "
                                      "command line") from err
                raise ConfigError(hydra_error(err)) from err
            overrides[at[0]] = "+" + overrides[at[0]]
    raise ConfigError("invalid config: the command line does not compose")


def preflight(args: list[str]) -> str | None:
    """Compose and validate a single run's command line before Hydra starts it: the one-line
    error, or ``None`` when it is valid. Multiruns and Hydra's own flags are left to Hydra."""
    if any(a.startswith("-") for a in args):
        return None
    try:
        task = task_of(compose(args))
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
    owner = lock_owner(resume_dir)
    if owner is not None and not (resume_dir / CHECKPOINT).exists():
        host, _, pid = owner.partition(" ")
        raise RunDirError(f"resume={str(task.resume)!r}: {resume_dir} is in use by a run in "
                          f"progress (pid {pid} on {host}) that has written no checkpoint "
                          "yet; wait for it to finish, or stop it (Ctrl-C writes a "
                          "checkpoint) and resume it then")
    saved = load_run_config(resume_dir)
    if (resume_dir / SUMMARY).exists():
        summary = read_summary(resume_dir)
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
    task = task_of(cfg)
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
        task = task_of(compose(args))
        if task.get("resume") is None:
            validate(task)
    except ConfigError as err:
        if verbose():
            raise
        fail(str(err))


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
        elif not verbose() and not any(a.startswith("-") for a in args):
            try:
                out_dir, extra = _plan(args)
            except ConfigError as err:
                fail(str(err))
            keep = [a for a in args
                    if override_key(a) not in ("hydra.run.dir", "hydra.output_subdir")]
            sys.argv = [sys.argv[0], *keep, *extra]
        _hydra_main()
    except KeyboardInterrupt as err:  # Ctrl-C (or SIGTERM) before the run started
        print(STOPPED, file=sys.stderr, flush=True)
        sys.exit(_signal_code(err))
    finally:
        if out_dir is not None:
            release(out_dir)
            remove_if_not_a_result(out_dir)


if __name__ == "__main__":
    main()
