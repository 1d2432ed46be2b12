"""Learning and perturbation curves of run dirs, grouped into panels, one curve per method.

Runs (read through ``robust_ac.run_dir``) are grouped by method: ``(algo.name,
algo.train_R)`` of their config (and ``algo.train_sigma`` when it is finite, the smoothed
methods). Each method is one curve: at every log step the median over its seeds, and the band
between the seeds' min and max (``iqr``: their 25th and 75th percentiles). Runs on different
envs go to different panels, and so do runs evaluated at different ``R`` when the column is a
``robust/`` one. ``perturb_panels`` gives the perturbation curves of the
``perturb_<param>.csv`` files instead. ``write_curves_csv`` writes the plotted numbers, and
``robust_ac.figures.draw_panels`` the figure; the command line is ``robust_ac.tools.plot``.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.run_dir import Method, RunDirError, last_error, method_of, read_config, read_metrics

PROG = "robust-ac-plot"
SCORE = "robust/worst_case_J"
MC_SCORE = "eval/greedy_return_mean"
ITERS_PER_S = "charts/iterations_per_s"
# cumulative counts, where a run logs one (today's charts/env_steps is one iteration's count)
ENV_STEP_COLUMNS = ("charts/total_env_steps", "charts/global_step")
WALL_COLUMNS = ("charts/wall_s", "time/wall_s")
X_CHOICES = ("iteration", "env_steps", "wall")
X_LABELS = {"iteration": "iteration", "env_steps": "env steps", "wall": "wall time (s)"}
CSV_FIELDS = ("env", "R", "y", "method", "x", "median", "low", "high", "n_seeds")


class PlotError(Exception):
    """A user error: one line on stderr, exit status 2."""


def _float(value: Any, default: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


@dataclass
class RunCurves:
    """One run dir: its config and its ``metrics.csv``, by iteration."""

    path: Path
    config: dict[str, Any]
    columns: list[str]  # metrics.csv's header, in order
    rows: dict[int, dict[str, float]]  # iteration -> column -> value (non-empty cells only)
    failed: bool = False

    @property
    def method(self) -> Method:
        return method_of(self.config)

    @property
    def env(self) -> str:
        return str((self.config.get("env") or {}).get("name", "?"))

    @property
    def R(self) -> float:
        return _float(self.config.get("R"), math.nan)

    @property
    def seed(self) -> Any:
        return self.config.get("seed")

    def has(self, column: str) -> bool:
        """Whether any log step holds a value of ``column``."""
        return any(column in row for row in self.rows.values())

    def series(self, column: str) -> dict[int, float]:
        """``iteration -> value`` where ``column`` has a finite value."""
        return {it: row[column] for it, row in self.rows.items()
                if column in row and math.isfinite(row[column])}


def load_run_curves(path: str | Path) -> RunCurves:
    """The run in ``path``: its config and its metrics (``PlotError`` where unreadable)."""
    path = Path(path)
    try:
        config = read_config(path)
        columns, rows = read_metrics(path)
    except RunDirError as err:
        raise PlotError(str(err)) from err
    return RunCurves(path, config, columns, rows, failed=last_error(path) is not None)


# ---------------------------------------------------------------------------- the x axis
def wall_series(run: RunCurves) -> dict[int, float] | None:
    """Seconds of training up to each log step: a logged wall column, else the sum of
    ``Δiteration / charts/iterations_per_s`` over the log steps (None: neither is logged)."""
    for column in WALL_COLUMNS:
        if run.has(column):
            return run.series(column)
    if not run.has(ITERS_PER_S):
        return None
    out: dict[int, float] = {}
    total, prev = 0.0, None
    for it, row in run.rows.items():
        if prev is not None:
            rate = row.get(ITERS_PER_S)
            if rate is None or not rate > 0:
                return None
            total += (it - prev) / rate
        out[it] = total
        prev = it
    return out


def env_step_series(run: RunCurves) -> dict[int, float] | None:
    for column in ENV_STEP_COLUMNS:
        if run.has(column):
            return run.series(column)
    return None


def x_series(runs: Sequence[RunCurves], x: str) -> tuple[str, list[dict[int, float]]]:
    """The x actually used (``iteration`` where the runs do not log ``x``: a note on stderr)
    and, per run, ``iteration -> x``."""
    if x == "iteration":
        return x, [{it: float(it) for it in r.rows} for r in runs]
    get = wall_series if x == "wall" else env_step_series
    series = [get(r) for r in runs]
    missing = [r for r, s in zip(runs, series, strict=True) if s is None]
    if not missing:
        return x, [s for s in series if s is not None]
    if x == "wall":
        why = f"no wall-clock column ({', '.join(WALL_COLUMNS)}) or {ITERS_PER_S} to sum"
    else:
        why = (f"no cumulative env-step column ({', '.join(ENV_STEP_COLUMNS)}; charts/env_steps"
               " is one iteration's count, not a total)")
    print(f"{PROG}: {len(missing)} of {len(runs)} runs log {why}, e.g. {missing[0].path}: "
          "x = iteration", file=sys.stderr)
    return "iteration", [{it: float(it) for it in r.rows} for r in runs]


# ------------------------------------------------------------------------------- bands
@dataclass
class BandRow:
    x: float
    median: float
    low: float
    high: float
    n_seeds: int


def seed_band(ys: Sequence[Mapping[Any, float]], xs: Sequence[Mapping[Any, float]],
              band: str = "minmax") -> list[BandRow]:
    """At each log step any seed has a value at: the median, and the min and max (``iqr``: the
    25th and 75th percentiles) of the seeds' values there, with x the median of those seeds'
    x (the same for all with ``x = iteration``) and their number."""
    steps = sorted(set().union(*(y.keys() for y in ys))) if ys else []
    out = []
    for it in steps:
        idx = [k for k, y in enumerate(ys) if it in y and it in xs[k]]
        if not idx:
            continue
        vals = np.array([ys[k][it] for k in idx])
        if band == "iqr":
            low, high = np.percentile(vals, [25.0, 75.0])
        else:
            low, high = vals.min(), vals.max()
        out.append(BandRow(float(np.median([xs[k][it] for k in idx])), float(np.median(vals)),
                           float(low), float(high), len(idx)))
    return sorted(out, key=lambda row: row.x)


@dataclass
class Panel:
    """One axis: one column of the runs of one env (and one R for a ``robust/`` column)."""

    env: str
    R: float | None
    y: str
    x: str
    curves: dict[Method, tuple[list[RunCurves], list[BandRow]]]
    param: str | None = None  # a perturbation panel: the parameter moved

    @property
    def title(self) -> str:
        if self.param is not None:
            return f"{self.env}: return as {self.param} moves"
        return self.env if self.R is None else f"{self.env}, R = {self.R:g}"

    @property
    def xlabel(self) -> str:
        if self.param is not None:
            return self.param if self.x == "value" else f"{self.param} / its trained value"
        return X_LABELS.get(self.x, self.x)

    @property
    def ylabel(self) -> str:
        return "mean return" if self.param is not None else self.y


def default_y(runs: Sequence[RunCurves]) -> str:
    """The main score of these runs: the greedy return where all log it, else worst-case J."""
    return MC_SCORE if runs and all(r.has(MC_SCORE) for r in runs) else SCORE


def _available(runs: Sequence[RunCurves]) -> list[str]:
    return sorted(set().union(*(r.columns for r in runs)))


def check_columns(runs: Sequence[RunCurves], ys: Sequence[str]) -> None:
    columns = set(_available(runs))
    for y in ys:
        if y not in columns:
            raise PlotError(f"unknown column {y!r}; metrics.csv columns: "
                            + ", ".join(_available(runs)))


def panels(runs: Sequence[RunCurves], ys: Sequence[str] | None, x: str = "iteration",
           band: str = "minmax") -> list[Panel]:
    """The runs grouped into panels (per y column, env and, for a ``robust/`` column, R) and,
    within each, into methods with their seed bands."""
    by_env: dict[str, list[RunCurves]] = {}
    for r in runs:
        by_env.setdefault(r.env, []).append(r)
    out = []
    wanted: list[str | None] = list(ys) if ys else [None]
    for y_given in wanted:
        for env in sorted(by_env):
            y = y_given or default_y(by_env[env])
            with_y = [r for r in by_env[env] if r.has(y)]
            if not with_y:
                print(f"{PROG}: no {env} run logs {y}: no panel", file=sys.stderr)
            elif len(with_y) < len(by_env[env]):
                print(f"{PROG}: {len(by_env[env]) - len(with_y)} of the {env} runs log no {y}, "
                      f"left out of its panel", file=sys.stderr)
            by_R: dict[float | None, list[RunCurves]] = {}
            for r in with_y:
                by_R.setdefault(r.R if y.startswith("robust/") else None, []).append(r)
            for R in sorted(by_R, key=lambda v: -math.inf if v is None else v):
                out.append(_panel(env, R, y, x, by_R[R], band))
    return out


def _panel(env: str, R: float | None, y: str, x: str, runs: list[RunCurves],
           band: str) -> Panel:
    by_method: dict[Method, list[RunCurves]] = {}
    for r in runs:
        by_method.setdefault(r.method, []).append(r)
    _, series = x_series(runs, x)  # x: what plot() found every run logs
    x_of = {id(r): s for r, s in zip(runs, series, strict=True)}
    curves = {}
    for method in sorted(by_method):
        group = sorted(by_method[method], key=lambda r: str(r.seed))
        seeds = [r.seed for r in group]
        if len(set(map(str, seeds))) < len(seeds):
            print(f"{PROG}: {method.label} on {env} has a seed more than once ({seeds}): each "
                  "run counts", file=sys.stderr)
        curves[method] = (group, seed_band([r.series(y) for r in group],
                                           [x_of[id(r)] for r in group], band))
    return Panel(env, R, y, x, curves)


# ----------------------------------------------------------------- perturbation curves
PERTURB_X = ("value", "factor")


def read_perturb(path: Path, x: str) -> tuple[dict[float, float], dict[float, float]]:
    """A run's ``perturb_<param>.csv`` (``robust_ac.tools.perturb``): ``key -> x`` and
    ``key -> mean return``, keyed by x rounded to 12 significant digits (so that the seeds'
    grids match)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = {x, "mean"} - set(reader.fieldnames or [])
        if missing:
            raise PlotError(f"{path} has no {' or '.join(sorted(missing))} column "
                            "(is it robust_ac.tools.perturb's per-run CSV?)")
        xs, ys = {}, {}
        for row in reader:
            try:
                xv, yv = float(row[x]), float(row["mean"])
            except (TypeError, ValueError):
                continue
            key = float(f"{xv:.12g}")
            xs[key], ys[key] = xv, yv
    return xs, ys


def perturb_panels(runs: Sequence[RunCurves], params: Sequence[str], x: str = "value",
                   band: str = "minmax") -> list[Panel]:
    """Per env and perturbed parameter (``params``, or every ``perturb_<param>.csv`` found),
    one curve per method: the median over its seeds of the mean return at each value."""
    found: dict[tuple[str, str], list[tuple[RunCurves, Path]]] = {}
    for r in runs:
        for path in sorted(r.path.glob("perturb_*.csv")):
            param = path.stem.removeprefix("perturb_")
            if not params or param in params:
                found.setdefault((r.env, param), []).append((r, path))
    if not found:
        which = ", ".join(f"perturb_{p}.csv" for p in params) if params else "perturb_<param>.csv"
        raise PlotError(f"no run found holds {which} (python -m robust_ac.tools.perturb "
                        "run=<run dir> param=<name> ... writes one)")
    out = []
    for env, param in sorted(found):
        by_method: dict[Method, list[tuple[RunCurves, Path]]] = {}
        for r, path in found[env, param]:
            by_method.setdefault(r.method, []).append((r, path))
        curves = {}
        for method in sorted(by_method):
            group = sorted(by_method[method], key=lambda rp: str(rp[0].seed))
            read = [read_perturb(path, x) for _, path in group]
            curves[method] = ([r for r, _ in group],
                              seed_band([ys for _, ys in read], [xs for xs, _ in read], band))
        out.append(Panel(env, None, f"perturb_{param}", x, curves, param=param))
    return out


# ------------------------------------------------------------------------------ output
def write_curves_csv(path: Path, figure_panels: Sequence[Panel]) -> None:
    """The plotted numbers: one row per panel, method and x (``CSV_FIELDS``)."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for p in figure_panels:
            for method, (_, rows) in p.curves.items():
                for row in rows:
                    w.writerow([p.env, "" if p.R is None else repr(p.R), p.y, method.label,
                                repr(row.x), repr(row.median), repr(row.low), repr(row.high),
                                row.n_seeds])


__all__ = ["CSV_FIELDS", "MC_SCORE", "PERTURB_X", "PROG", "SCORE", "X_CHOICES", "X_LABELS",
           "BandRow", "Method", "Panel", "PlotError", "RunCurves", "check_columns",
           "default_y", "env_step_series", "load_run_curves", "panels", "perturb_panels",
           "read_perturb", "seed_band", "wall_series", "write_curves_csv", "x_series"]
