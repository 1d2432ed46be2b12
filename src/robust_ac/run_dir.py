"""The run directory: its files, reading its config and metrics, finding runs, a run's method.

Every tool (train, perturb, plot, the studies) reads a run directory through this module, and
no other module opens a run's ``config.yaml`` or ``metrics.csv``. It imports no learner, so
evaluators may use it too. A run directory holds (written by ``robust_ac.trainer`` and
``robust_ac.logging``):

- ``config.yaml``: the resolved config of the run;
- ``metrics.csv``: one row per log step (``iteration`` first, then the metric columns);
- ``checkpoint.pt``: the state-dict checkpoint (``robust_ac.checkpoint``);
- ``summary.json``: the final result, written last (its presence means the run finished);
- ``policy.pt``: the trained policy (``robust_ac.policy_io``);
- ``error.txt``: why a failed run stopped;
- ``.lock``: ``"<host> <pid>"`` of the process writing it (``claim``/``release``).

The writing side (``write_config``, ``truncate_metrics``, ``write_error``) and the lock that
keeps two runs out of one directory (``claim``, ``release``, ``holds_run``) are here too.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import socket
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from robust_ac.errors import ConfigError
from robust_ac.footprint import human_bytes

CONFIG = "config.yaml"
METRICS = "metrics.csv"
SUMMARY = "summary.json"
ERROR = "error.txt"
CHECKPOINT = "checkpoint.pt"
POLICY = "policy.pt"
RUN_FILES = (CONFIG, METRICS, CHECKPOINT, SUMMARY)  # a dir with one of them holds a run
LOCK = ".lock"  # "<host> <pid>" of the process writing the run dir, removed when it ends
HYDRA_FILES = {".hydra", "train.log", "main.log", LOCK}  # what Hydra (and the lock) leave


class RunDirError(ConfigError):
    """A run directory that cannot be read or written; the message names it and the reason."""


# ------------------------------------------------------------------------- a run's config
def read_config(path: str | Path) -> dict[str, Any]:
    """The resolved ``config.yaml`` of the run in ``path`` as plain data (``RunDirError``
    when it is missing, not YAML, or not a mapping)."""
    file = Path(path) / CONFIG
    if not file.is_file():
        raise RunDirError(f"{path} holds no {CONFIG} (not a run directory of train.py)")
    try:
        config = yaml.safe_load(file.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise RunDirError(f"{file} is not valid YAML ({err})".replace("\n", " ")) from err
    if not isinstance(config, dict):
        raise RunDirError(f"{file} is not a run's config")
    return config


def load_config(path: str | Path) -> DictConfig:
    """The ``config.yaml`` of the run in ``path`` as an OmegaConf config (not validated:
    ``robust_ac.build.validate`` does that; ``RunDirError`` when missing or unreadable)."""
    file = Path(path) / CONFIG
    if not file.is_file():
        raise RunDirError(f"{path} holds no {CONFIG} (not a run directory of train.py)")
    try:
        config = OmegaConf.load(file)
    except Exception as err:  # yaml and OmegaConf errors alike
        raise RunDirError(f"{file} is not valid YAML ({type(err).__name__}: {err})"
                          .replace("\n", " ")) from err
    if not isinstance(config, DictConfig):
        raise RunDirError(f"{file} is not a run's config")
    return config


def _float(value: Any, default: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


@dataclass(frozen=True, order=True)
class Method:
    """What a run trained with: the algorithm and its training radius (and temperature)."""

    algo: str
    train_R: float
    train_sigma: float = math.inf

    @property
    def label(self) -> str:
        text = f"{self.algo} train_R={self.train_R:g}"
        return text if math.isinf(self.train_sigma) else f"{text} σ={self.train_sigma:g}"


def method_of(config: dict[str, Any]) -> Method:
    """The method of a run from its resolved config (``read_config``)."""
    algo = config.get("algo") or {}
    return Method(str(algo.get("name", "?")), _float(algo.get("train_R"), math.nan),
                  _float(algo.get("train_sigma"), math.inf))


# ------------------------------------------------------------------------ a run's metrics
def read_metrics(path: str | Path) -> tuple[list[str], dict[int, dict[str, float]]]:
    """The ``metrics.csv`` of the run in ``path``: its columns (``iteration`` left out) and
    its rows by iteration (a repeated iteration: the last row wins; empty or unparsable cells
    are left out; ``RunDirError`` without an ``iteration`` column)."""
    file = Path(path) / METRICS
    with file.open(newline="") as f:
        reader = csv.DictReader(f)
        columns = list(reader.fieldnames or [])
        if "iteration" not in columns:
            raise RunDirError(f"{file} has no 'iteration' column")
        rows: dict[int, dict[str, float]] = {}
        for raw in reader:
            try:
                it = int(float(raw["iteration"]))
            except (TypeError, ValueError):
                continue
            row: dict[str, float] = {}
            for key, cell in raw.items():
                if key is None or key == "iteration" or cell in (None, ""):
                    continue
                try:
                    row[key] = float(cell)
                except ValueError:
                    continue
            rows[it] = row
    return [c for c in columns if c != "iteration"], dict(sorted(rows.items()))


# ------------------------------------------------------------------------- finding runs
def is_run_dir(path: str | Path) -> bool:
    """Whether ``path`` holds a run (its ``config.yaml`` and ``metrics.csv``)."""
    path = Path(path)
    return (path / CONFIG).is_file() and (path / METRICS).is_file()


def find_run_dirs(paths: Iterable[str | Path]) -> list[Path]:
    """Run dirs among ``paths`` and (recursively) under them, each once; hidden dirs are
    skipped and a run dir's own subfolders are not searched (``RunDirError`` for a path that
    is not a directory)."""
    found: list[Path] = []

    def walk(path: Path) -> None:
        if is_run_dir(path):
            found.append(path)
            return
        for child in sorted(p for p in path.iterdir() if p.is_dir()):
            if not child.name.startswith("."):
                walk(child)

    for p in paths:
        path = Path(p)
        if not path.is_dir():
            raise RunDirError(f"{path} is not a directory")
        walk(path)
    unique = dict.fromkeys(p.resolve() for p in found)
    return [Path(p) for p in unique]


def last_error(path: str | Path) -> str | None:
    """The last line of a failed run's ``error.txt`` (``None``: the run did not fail)."""
    file = Path(path) / ERROR
    if not file.exists():
        return None
    lines = file.read_text().strip().splitlines()
    return lines[-1] if lines else "failed"


# ------------------------------------------------------------- a sweep directory's runs
J_COLUMN = "robust/worst_case_J"
MDP = "mdp.npz"


@dataclass
class Run:
    """One job of a sweep (``python train.py -m ... hydra.sweep.dir=DIR``), as found on disk:
    its config, the worst-case J at its log steps, its summary once finished."""

    path: Path
    config: dict[str, Any]
    iterations: np.ndarray  # log steps (L,)
    J: np.ndarray  # worst-case J at the log steps (L,)
    summary: dict[str, Any] | None  # None: the job did not finish
    error: str | None = None  # the last line of error.txt, for a failed job

    @property
    def finished(self) -> bool:
        return self.summary is not None and self.error is None

    @property
    def result(self) -> dict[str, Any]:
        """The ``summary.json`` of a finished run (``ValueError`` for an unfinished one)."""
        if self.summary is None or self.error is not None:
            raise ValueError(f"{self.path} did not finish"
                             + (f": {self.error}" if self.error else ""))
        return self.summary

    def get(self, key: str) -> Any:
        """A dotted config key (``algo.name``, ``R``, ``model.policy``)."""
        node: Any = self.config
        for part in key.split("."):
            node = node[part]
        return node


def worst_case_curve(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The log steps of the run in ``path`` that logged a worst-case J, and that J (empty
    arrays without a ``metrics.csv``)."""
    if not (Path(path) / METRICS).exists():
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    _, rows = read_metrics(path)
    steps = [it for it, row in rows.items() if J_COLUMN in row]
    return (np.asarray(steps, dtype=np.int64),
            np.asarray([rows[it][J_COLUMN] for it in steps], dtype=np.float64))


def load_run(path: str | Path) -> Run | None:
    """The run in ``path``, or None when it holds no ``config.yaml`` (not a run dir)."""
    path = Path(path)
    if not (path / CONFIG).exists():
        return None
    iters, J = worst_case_curve(path)
    summary = read_summary(path) if (path / SUMMARY).exists() else None
    return Run(path, read_config(path), iters, J, summary, last_error(path))


def load_runs(sweep_dir: str | Path) -> list[Run]:
    """Every run directory directly under ``sweep_dir`` (sorted by name)."""
    runs = [load_run(p) for p in sorted(Path(sweep_dir).iterdir()) if p.is_dir()]
    return [r for r in runs if r is not None]


def failed_dirs(sweep_dir: str | Path) -> list[Path]:
    """Job directories of ``sweep_dir`` that wrote ``error.txt``."""
    return sorted(p.parent for p in Path(sweep_dir).glob(f"*/{ERROR}"))


def load_mdp(path: str | Path) -> Any:
    """The ``TabularMDP`` a tabular run trained on (its ``mdp.npz``)."""
    from robust_ac.mdp import TabularMDP

    with np.load(Path(path) / MDP) as d:
        return TabularMDP(d["P"], d["r"], float(d["gamma"]), d["rho"])


# ----------------------------------------------------------------- writing a run's files
def read_summary(path: str | Path) -> dict[str, Any]:
    """The ``summary.json`` of the finished run in ``path``."""
    result: dict[str, Any] = json.loads((Path(path) / SUMMARY).read_text())
    return result


def write_config(path: str | Path, cfg: Any) -> None:
    """The resolved ``config.yaml`` of a new run."""
    (Path(path) / CONFIG).write_text(OmegaConf.to_yaml(cfg, resolve=True))


def truncate_metrics(path: str | Path, last_iteration: int) -> None:
    """Drop the ``metrics.csv`` rows logged after the checkpoint being resumed (they will be
    logged again)."""
    file = Path(path) / METRICS
    if not file.exists():
        return
    lines = file.read_text().splitlines(keepends=True)
    kept = lines[:1] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) <= last_iteration]
    file.write_text("".join(kept))


def write_error(path: str | Path, text: str) -> None:
    """``error.txt`` of a failed job of a sweep (the sweep goes on; a failed write is
    ignored)."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        (Path(path) / ERROR).write_text(text)
    except OSError:
        pass


def holds_run(path: Path) -> list[str]:
    """The run files (config.yaml, metrics.csv, checkpoint.pt, summary.json) in ``path``."""
    return [name for name in RUN_FILES if (path / name).exists()]


def lock_owner(path: Path) -> str | None:
    """``"<host> <pid>"`` of the live process holding ``path``'s lock, else ``None``."""
    try:
        owner = (path / LOCK).read_text().strip()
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


def holds_lock(path: Path) -> bool:
    """Whether this process holds ``path``'s lock."""
    return lock_owner(path) == f"{socket.gethostname()} {os.getpid()}"


def os_error_reason(err: OSError) -> str:
    """An OS error in a few words, naming the path where it is not the run dir itself."""
    if isinstance(err, FileExistsError):
        return "a file of that name exists"
    if isinstance(err, NotADirectoryError) and err.filename:
        files = [p for p in Path(err.filename).parents if p.exists() and not p.is_dir()]
        return f"{files[0] if files else 'a part of the path'} is a file, not a directory"
    return f"{err.strerror or err}: {err.filename}" if err.filename else str(err.strerror or err)


def claim(path: Path, need: int = 0) -> None:
    """Create ``path`` and its lock file (``RunDirError`` when another live process holds
    it, when it cannot be written, or when its file system has less than ``need`` bytes
    free)."""
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                fd = os.open(path / LOCK, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                break
            except FileExistsError:
                owner = lock_owner(path)
                if owner is not None:
                    host, _, pid = owner.partition(" ")
                    raise RunDirError(f"{path} is in use by another run (pid {pid} on "
                                      f"{host}); wait for it or choose another "
                                      "hydra.run.dir") from None
                (path / LOCK).unlink(missing_ok=True)  # stale
        with os.fdopen(fd, "w") as f:
            f.write(f"{socket.gethostname()} {os.getpid()}\n")
        stat = os.statvfs(path)
    except OSError as err:
        raise RunDirError(f"cannot write the run directory {path} ({os_error_reason(err)}); "
                          "choose another with hydra.run.dir=...") from err
    free = stat.f_bavail * stat.f_frsize
    if free < need:
        release(path)
        if created:
            shutil.rmtree(path, ignore_errors=True)
        raise RunDirError(f"cannot write the run directory {path} (its file system has "
                          f"{human_bytes(free)} free, this run writes about "
                          f"{human_bytes(need)}); free some space or choose another with "
                          "hydra.run.dir=...")


def release(path: Path) -> None:
    """Remove ``path``'s lock if this process holds it."""
    if holds_lock(path):
        (path / LOCK).unlink(missing_ok=True)


def remove_if_not_a_result(path: Path) -> None:
    """Delete a run dir that holds no training output (only Hydra's own files)."""
    if not path.is_dir() or (path / SUMMARY).exists():
        return
    ours = {p.name for p in path.iterdir()} - HYDRA_FILES
    if not ours:
        shutil.rmtree(path, ignore_errors=True)


def checkpoint_note(path: Path) -> str:
    """Where the last good checkpoint of a failed run is, or that there is none."""
    file = path / CHECKPOINT
    if not file.exists():
        return f"no checkpoint was written (set checkpoint_every to keep one); logs in {path}"
    return f"the last good checkpoint is kept in {file} (resume with: resume={path})"
