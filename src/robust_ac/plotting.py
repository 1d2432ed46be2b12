"""A sweep's runs as found on disk, and bands over their seeds.

A sweep directory (``python train.py -m ... hydra.sweep.dir=DIR``) holds one run directory
per job, each with the resolved ``config.yaml``, ``metrics.csv`` (the evaluated worst-case J
at every log step), ``summary.json`` once finished, ``error.txt`` when the job failed and,
with ``save_policies=true``, ``policies.npz`` (the input of ``robust_ac.paper_eval``).

``load_runs`` reads them, ``select`` picks finished runs by config keys, ``seed_band`` gives
the median and 5-95 percentiles of J over the seeds of a group, ``draw_band`` draws one on a
matplotlib axis (matplotlib is imported by the caller: ``pip install -e ".[plots]"``). The
paper's figures and tables are built on this by ``scripts/reproduce.py``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

J_COLUMN = "robust/worst_case_J"
PERCENTILES = (5.0, 50.0, 95.0)


@dataclass
class Run:
    """One job of a sweep, as found on disk."""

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


def _read_metrics(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if not path.exists():
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    iters, J = [], []
    with path.open() as f:
        for row in csv.DictReader(f):
            if row.get(J_COLUMN) in (None, ""):
                continue
            iters.append(int(row["iteration"]))
            J.append(float(row[J_COLUMN]))
    return np.asarray(iters, dtype=np.int64), np.asarray(J, dtype=np.float64)


def load_run(path: str | Path) -> Run | None:
    """The run in ``path``, or None when it holds no ``config.yaml`` (not a run dir)."""
    path = Path(path)
    cfg_path = path / "config.yaml"
    if not cfg_path.exists():
        return None
    config = yaml.safe_load(cfg_path.read_text())
    iters, J = _read_metrics(path / "metrics.csv")
    summary_path = path / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    err_path = path / "error.txt"
    error = None
    if err_path.exists():
        lines = err_path.read_text().strip().splitlines()
        error = lines[-1] if lines else "failed"
    return Run(path, config, iters, J, summary, error)


def load_runs(sweep_dir: str | Path) -> list[Run]:
    """Every run directory directly under ``sweep_dir`` (sorted by name)."""
    sweep_dir = Path(sweep_dir)
    runs = [load_run(p) for p in sorted(sweep_dir.iterdir()) if p.is_dir()]
    return [r for r in runs if r is not None]


def failed_dirs(sweep_dir: str | Path) -> list[Path]:
    """Job directories of ``sweep_dir`` that wrote ``error.txt``."""
    return sorted(p.parent for p in Path(sweep_dir).glob("*/error.txt"))


def _match(value: Any, target: Any) -> bool:
    if isinstance(target, float) or isinstance(value, float):
        try:
            a, b = float(value), float(target)
        except (TypeError, ValueError):
            return False
        return a == b or (math.isinf(a) and math.isinf(b) and a > 0 and b > 0) or \
            math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return bool(value == target)


def select(runs: Iterable[Run], **keys: Any) -> list[Run]:
    """Finished runs whose dotted config keys (``__`` for ``.``) equal the given values,
    sorted by seed."""
    out = []
    for run in runs:
        if not run.finished or run.J.size == 0:
            continue
        if all(_match(run.get(k.replace("__", ".")), v) for k, v in keys.items()):
            out.append(run)
    return sorted(out, key=lambda r: int(r.get("seed")))


def percentile_band(curves: np.ndarray, axis: int = 0) -> tuple[np.ndarray, ...]:
    """``(p5, median, p95)`` of ``curves`` along ``axis``."""
    return tuple(np.percentile(curves, PERCENTILES, axis=axis))


def seed_band(runs: Sequence[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(iterations, p5, median, p95)`` of J over the runs' seeds.

    Runs are cut to their common length (a job that logged fewer steps shortens the band).
    """
    L = min(r.J.size for r in runs)
    curves = np.stack([r.J[:L] for r in runs])
    lo, med, hi = percentile_band(curves)
    return runs[0].iterations[:L], lo, med, hi


def draw_band(ax: Any, x: np.ndarray, lo: np.ndarray, med: np.ndarray, hi: np.ndarray,
              color: str, label: str) -> None:
    """The median as a line and the ``[lo, hi]`` band shaded, on a matplotlib axis."""
    ax.plot(x, med, color=color, label=label, lw=1.6)
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)


def load_mdp(run_dir: str | Path) -> Any:
    """The ``TabularMDP`` a run trained on (its ``mdp.npz``)."""
    from robust_ac.mdp import TabularMDP

    with np.load(Path(run_dir) / "mdp.npz") as d:
        return TabularMDP(d["P"], d["r"], float(d["gamma"]), d["rho"])


def is_png(path: str | Path) -> bool:
    """Whether ``path`` starts with the PNG signature."""
    with Path(path).open("rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"
