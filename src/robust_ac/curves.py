"""Learning and perturbation curves of run dirs, grouped into panels, one curve per method.

Runs (read through ``robust_ac.run_dir``) are grouped by method: ``(algo.name,
algo.train_R)`` of their config (and ``algo.train_sigma`` when it is finite, the smoothed
methods). Each method is one curve: at every log step the median over its seeds, and the band
between the seeds' min and max (``iqr``: their 25th and 75th percentiles). Runs on different
envs go to different panels, and so do runs evaluated at different ``R`` when the column is a
``robust/`` one. ``perturb_panels`` gives the perturbation curves of the
``perturb_<param>.csv`` files instead, and a heat map (``GridPanel``) per method of each 2-D
grid's ``perturb_<a>_<b>.csv``. ``write_curves_csv`` (and ``write_grid_csv``) write the
plotted numbers, and ``robust_ac.figures.draw_panels`` the figure; the command line is
``robust_ac.tools.plot``.
"""

from __future__ import annotations

import csv
import json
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
GRID_CSV_FIELDS = ("env", "R", "grid", "method", "a", "a_value", "b", "b_value", "median",
                   "low", "high", "n_seeds")
UNCERTAINTY = "R-contamination"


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
                   band: str = "minmax") -> list[Panel | GridPanel]:
    """Per env and perturbed parameter (``params``, or every ``perturb_<param>.csv`` found),
    one curve per method: the median over its seeds of the mean return at each value; per 2-D
    grid (``perturb_<a>_<b>.csv``; ``params`` may name it ``<a>_<b>``) a heat map per
    method, the median over its seeds at each point."""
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
    out: list[Panel | GridPanel] = []
    for env, param in sorted(found):
        with found[env, param][0][1].open(newline="") as f:
            fields = next(csv.reader(f), [])
        if "mean" not in fields and any(c.endswith("_mean") for c in fields):  # a 2-D grid
            out.extend(_grid_panels(env, f"perturb_{param}", found[env, param], band))
            continue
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


# ----------------------------------------------------------------- 2-D grids: heat maps
def nominal_inside(nominal: Mapping[str, float], axes: Mapping[str, Sequence[float]]) -> bool:
    """Whether the nominal point lies within the grid's box (both ends included)."""
    return all(min(v) <= nominal[k] <= max(v) for k, v in axes.items())


def grid_title(env: str, method: str, R: float | None, nominal: Mapping[str, float] | None,
               axes: Mapping[str, Sequence[float]], seeds: int = 1) -> str:
    """A heat map's title: the env, the method, R and the uncertainty set; then where the
    nominal point is (marked ``x`` on the map) or that it lies outside the grid."""
    radius = f"R = {R:g}" if R is not None and math.isfinite(R) else "R not recorded"
    head = f"{env}: {method}, {radius} ({UNCERTAINTY})"
    if seeds > 1:
        head += f", median of {seeds} seeds"
    if nominal is None or any(k not in nominal for k in axes):
        return f"{head}\nthe nominal point is not recorded"
    at = ", ".join(f"{k} {nominal[k]:.4g}" for k in axes)
    if nominal_inside(nominal, axes):
        return f"{head}\nnominal ({at}): x"
    return f"{head}\nnominal ({at}) lies outside the grid"


@dataclass
class GridPanel:
    """One method's heat map of a 2-D grid: per point the median over its seeds of the mean
    return (``low``, ``high``: the band's ends), rows the first name."""

    env: str
    R: float | None
    grid: str  # the file stem, perturb_<a>_<b>
    method: Method
    axes: dict[str, list[float]]
    median: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n_seeds: int
    nominal: dict[str, float] | None = None
    y: str = "greedy_mean"

    @property
    def title(self) -> str:
        return grid_title(self.env, self.method.label, self.R, self.nominal, self.axes,
                          self.n_seeds)

    @property
    def inside(self) -> bool | None:
        """Whether the nominal point is on the map (None: not recorded)."""
        return None if self.nominal is None else nominal_inside(self.nominal, self.axes)


def read_grid(path: Path) -> tuple[dict[str, list[float]], str, np.ndarray, dict[str, Any]]:
    """A run's ``perturb_<a>_<b>.csv``: the axes, the mean column (``greedy_mean`` or
    ``sampled_mean``), the means ``(len a, len b)`` and the JSON record beside it ({} if
    none)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        fields = list(reader.fieldnames or [])
        means = [c for c in fields if c.endswith("_mean")]
        first = fields.index(means[0]) if means else 0
        names = fields[:first]
        if len(names) != 2:
            raise PlotError(f"{path} has no mean or value column, nor two parameter columns "
                            "before a <mode>_mean column (is it robust_ac.tools.perturb's "
                            "per-run CSV?)")
        rows = list(reader)
    try:
        a, b, y = (np.array([float(r[c]) for r in rows]) for c in (*names, means[0]))
    except (TypeError, ValueError):
        raise PlotError(f"{path}: a value is not a number") from None
    axes = {names[0]: sorted(set(a.tolist())), names[1]: sorted(set(b.tolist()))}
    table = np.full((len(axes[names[0]]), len(axes[names[1]])), math.nan)
    if len(rows) != table.size:
        raise PlotError(f"{path}: its rows are not a product grid of {names[0]} x {names[1]}")
    table[np.searchsorted(axes[names[0]], a), np.searchsorted(axes[names[1]], b)] = y
    side = path.with_suffix(".json")
    record = json.loads(side.read_text()) if side.is_file() else {}
    return axes, means[0], table, record


def _grid_panels(env: str, stem: str, group: list[tuple[RunCurves, Path]],
                 band: str) -> list[GridPanel]:
    by_method: dict[Method, list[tuple[RunCurves, Path]]] = {}
    for r, path in group:
        by_method.setdefault(r.method, []).append((r, path))
    out = []
    for method in sorted(by_method):
        read = [read_grid(path) for _, path in by_method[method]]
        axes, y, _, record = read[0]
        if any(other[0] != axes for other in read[1:]):
            raise PlotError(f"the {method.label} runs' {stem}.csv grids differ; re-run "
                            "robust-ac-perturb with one grid for all of them")
        tables = np.stack([t for _, _, t, _ in read])
        q = (0, 100) if band == "minmax" else (25, 75)
        low, high = np.percentile(tables, q, axis=0)
        R = record.get("R")
        R = by_method[method][0][0].R if R is None else float(R)
        nominal = record.get("nominal")
        out.append(GridPanel(env, R, stem, method, axes, np.median(tables, axis=0), low, high,
                             len(read), None if nominal is None else
                             {k: float(v) for k, v in nominal.items()}, y))
    return out


# ------------------------------------------------------------------------------ output
def write_grid_csv(path: Path, grid_panels: Sequence[GridPanel]) -> None:
    """The heat maps' numbers: one row per panel and point (``GRID_CSV_FIELDS``)."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(GRID_CSV_FIELDS)
        for p in grid_panels:
            a, b = p.axes
            for i, av in enumerate(p.axes[a]):
                for j, bv in enumerate(p.axes[b]):
                    w.writerow([p.env, "" if p.R is None else repr(p.R), p.grid,
                                p.method.label, a, repr(av), b, repr(bv),
                                repr(float(p.median[i, j])), repr(float(p.low[i, j])),
                                repr(float(p.high[i, j])), p.n_seeds])


def write_curves_csv(path: Path, figure_panels: Sequence[Panel | GridPanel]) -> None:
    """The plotted numbers: one row per panel, method and x (``CSV_FIELDS``)."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for p in figure_panels:
            if isinstance(p, GridPanel):
                continue  # write_grid_csv
            for method, (_, rows) in p.curves.items():
                for row in rows:
                    w.writerow([p.env, "" if p.R is None else repr(p.R), p.y, method.label,
                                repr(row.x), repr(row.median), repr(row.low), repr(row.high),
                                row.n_seeds])


__all__ = [
    "CSV_FIELDS",
    "GRID_CSV_FIELDS",
    "MC_SCORE",
    "PERTURB_X",
    "PROG",
    "SCORE",
    "UNCERTAINTY",
    "X_CHOICES",
    "X_LABELS",
    "BandRow",
    "GridPanel",
    "Method",
    "Panel",
    "PlotError",
    "RunCurves",
    "check_columns",
    "default_y",
    "env_step_series",
    "grid_title",
    "load_run_curves",
    "nominal_inside",
    "panels",
    "perturb_panels",
    "read_grid",
    "read_perturb",
    "seed_band",
    "wall_series",
    "write_curves_csv",
    "write_grid_csv",
    "x_series",
]
