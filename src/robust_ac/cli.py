"""The Hydra entry point (``train.py``, console script ``robust-ac-train``).

Bad config values exit with status 2 and a one-line message (set ``HYDRA_FULL_ERROR=1`` for
the traceback) and leave no run directory behind. In a multirun a failing job writes
``error.txt`` into its run dir and the sweep goes on; the sweep exits non-zero at the end,
listing the failures.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig

from robust_ac.build import validate
from robust_ac.checkpoint import CHECKPOINT
from robust_ac.config import ConfigError
from robust_ac.trainer import SUMMARY, NonFiniteError, TrainingInterrupted, load_run_config
from robust_ac.trainer import train as run_training

log = logging.getLogger("robust_ac")
CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "configs")
ERROR_FILE = "error.txt"



def _verbose() -> bool:
    return os.environ.get("HYDRA_FULL_ERROR") == "1"


def _remove_if_not_a_result(out_dir: Path) -> None:
    """Delete a run dir that holds no training output (only Hydra's own files)."""
    if not out_dir.exists() or (out_dir / SUMMARY).exists():
        return
    ours = {p.name for p in out_dir.iterdir()} - {".hydra", "train.log", "main.log"}
    if not ours:
        shutil.rmtree(out_dir, ignore_errors=True)


def _checkpoint_note(out_dir: Path) -> str:
    """Where the last good checkpoint of a failed run is, or that there is none."""
    path = out_dir / CHECKPOINT
    if not path.exists():
        return f"no checkpoint was written (set checkpoint_every to keep one); logs in {out_dir}"
    return f"the last good checkpoint is kept in {path} (resume with: resume={out_dir})"


def run(cfg: DictConfig) -> dict[str, Any] | None:
    """Train one config in Hydra's output dir; turn known failures into clear exits."""
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    multirun = hc.mode == RunMode.MULTIRUN
    try:
        if cfg.resume is not None:
            resume_dir = Path(hydra.utils.to_absolute_path(str(cfg.resume)))
            _remove_if_not_a_result(out_dir)
            saved = load_run_config(resume_dir)  # a ConfigError when it is no run dir
            ignored = [o for o in hc.overrides.task
                       if o.split("=", 1)[0].lstrip("+~") not in ("resume", "progress")]
            if ignored:
                print(f"warning: resume continues {resume_dir} with its saved config.yaml; "
                      f"ignoring {' '.join(ignored)}", file=sys.stderr)
            out_dir = resume_dir
            saved.resume = str(resume_dir)
            saved.progress = cfg.progress
            cfg = saved
        summary = run_training(cfg, out_dir)
    except ConfigError as err:
        _remove_if_not_a_result(out_dir)
        if multirun:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / ERROR_FILE).write_text(str(err))
            log.error("%s", err)
            return None
        if _verbose():
            raise
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except TrainingInterrupted as err:
        print(f"interrupted: {err}", file=sys.stderr)
        sys.exit(130)
    except Exception as err:  # a failed job must not take the sweep down
        if not multirun:
            if _verbose() or not isinstance(err, NonFiniteError):
                raise
            print(f"error: {err}; {_checkpoint_note(out_dir)}", file=sys.stderr)
            sys.exit(1)
        (out_dir / ERROR_FILE).write_text(traceback.format_exc())
        log.error("job %s failed: %s", hc.job.num, err)
        return None
    log.info("summary: %s", summary)
    return summary


class FailureReport(Callback):
    """At the end of a multirun, list the jobs that wrote ``error.txt`` and exit non-zero."""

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


def preflight(args: list[str]) -> str | None:
    """Compose and validate a single run's command line before Hydra starts it: the one-line
    error, or ``None`` when it is valid. Multiruns and Hydra's own flags are left to Hydra."""
    if any(a.startswith("-") for a in args):
        return None
    overrides = [a for a in args if not a.lstrip("+~").startswith(("hydra.", "hydra/"))]
    try:
        with hydra.initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
            cfg = hydra.compose("config", overrides=overrides)
        if cfg.get("resume") is None:
            validate(cfg)
    except ConfigError as err:
        return str(err)
    except Exception as err:  # Hydra's composition and override-parsing errors
        cause = str(err.__cause__ or "")
        if "not in struct" in cause:
            key = cause.split("full_key:", 1)[-1].split()[0] if "full_key:" in cause else "?"
            return (f"invalid config: {key} is not a key of this config; allowed: the keys "
                    "that --cfg job prints for the same command line")
        text = " ".join(str(err).split("Config search path")[0].split())
        return f"invalid config: {text}"
    return None


def main() -> None:
    """``python train.py [overrides]``: a config error is one line and exit status 2."""
    problem = None if _verbose() else preflight(sys.argv[1:])
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        sys.exit(2)
    _hydra_main()


if __name__ == "__main__":
    main()
