"""Learning curves of your own runs, one per method with a band over the seeds.

    python -m robust_ac.plot <run or sweep dirs...> [--y COLUMN ...]
                             [--x iteration|env_steps|wall] [--band minmax|iqr] [--out FILE.png]
    python -m robust_ac.plot <run or sweep dirs...> --perturb [PARAM ...] [--x value|factor]

(also ``robust-ac-plot``). Every directory holding ``config.yaml`` and ``metrics.csv`` is a
run (sweep dirs are searched recursively). Runs are grouped by method: ``(algo.name,
algo.train_R)`` from their ``config.yaml`` (and ``algo.train_sigma`` when it is finite, the
smoothed methods). Each method is one curve: at every log step the median over its seeds, and
the band between the seeds' min and max (``--band iqr``: their 25th and 75th percentiles); a
method with one seed is the line alone. Runs on different envs go to different panels, and so
do runs evaluated at different ``R`` when the column is a ``robust/`` one (a worst-case value
at the run's ``R``: ``ac`` trains at ``train_R = 0`` but is scored at ``R``).

``--y``: any ``metrics.csv`` column, several for several rows of panels; by default the run's
main score: ``eval/greedy_return_mean`` where the runs log it (Monte-Carlo evaluation, discrete
actions), else ``robust/worst_case_J``. ``--x``: ``iteration`` (the default); ``wall``: the
training loop's time up to each log step, summed from ``charts/iterations_per_s`` (each seed's
own; the median over the seeds is the x of the curve; the evaluations of the earlier log steps
are in it, that of the step itself is not, nor the set-up); ``env_steps``: a cumulative env-step
column, when the runs log one (``charts/env_steps`` is the count of one iteration, not a total:
without such a column this says so in one line and plots against iterations).

``--perturb``: the perturbation curves instead, from the ``perturb_<param>.csv`` that
``python -m robust_ac.perturb`` wrote into each run dir (every parameter found, or the ones
named): one panel per env and parameter, per method the median over its seeds of the mean
return at each value, with the same band; ``--x factor``: against the value over the run's own.

Writes the figure (``--out``, default ``curves.png``) and the plotted numbers next to it as CSV
(``curves.csv``: ``env, R, y, method, x, median, low, high, n_seeds``; ``R`` is empty where the
panel is not split by it). A failed run (``error.txt``) is left out with a note. Errors (no run
dirs, an unknown column, ...) are one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml

from robust_ac.plotting import draw_band

PROG = "robust_ac.plot"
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


def _float(value: Any, default: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def method_of(config: dict[str, Any]) -> Method:
    """The method of a run from its resolved ``config.yaml``."""
    algo = config.get("algo") or {}
    return Method(str(algo.get("name", "?")), _float(algo.get("train_R"), math.nan),
                  _float(algo.get("train_sigma"), math.inf))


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


def is_run_dir(path: Path) -> bool:
    return (path / "config.yaml").is_file() and (path / "metrics.csv").is_file()


def find_run_dirs(paths: Iterable[str | Path]) -> list[Path]:
    """Run dirs among ``paths`` and (recursively) under them; hidden dirs are skipped and a
    run dir's own subfolders are not searched."""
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
            raise PlotError(f"{path} is not a directory")
        walk(path)
    unique = dict.fromkeys(p.resolve() for p in found)
    return [Path(p) for p in unique]


def read_metrics(path: Path) -> tuple[list[str], dict[int, dict[str, float]]]:
    """A ``metrics.csv``'s header and its rows by iteration (a repeated iteration: the last
    row wins; unparsable cells are left out)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        columns = list(reader.fieldnames or [])
        if "iteration" not in columns:
            raise PlotError(f"{path} has no 'iteration' column")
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


def load_run(path: str | Path) -> RunCurves:
    path = Path(path)
    try:
        config = yaml.safe_load((path / "config.yaml").read_text()) or {}
    except yaml.YAMLError as err:
        raise PlotError(f"{path / 'config.yaml'} is not valid YAML ({err})".replace("\n", " "))\
            from err
    if not isinstance(config, dict):
        raise PlotError(f"{path / 'config.yaml'} is not a run's config")
    columns, rows = read_metrics(path / "metrics.csv")
    return RunCurves(path, config, columns, rows, failed=(path / "error.txt").exists())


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
    """A run's ``perturb_<param>.csv`` (``robust_ac.perturb``): ``key -> x`` and
    ``key -> mean return``, keyed by x rounded to 12 significant digits (so that the seeds'
    grids match)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = {x, "mean"} - set(reader.fieldnames or [])
        if missing:
            raise PlotError(f"{path} has no {' or '.join(sorted(missing))} column "
                            "(is it robust_ac.perturb's per-run CSV?)")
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
        raise PlotError(f"no run found holds {which} (python -m robust_ac.perturb run=<run dir> "
                        "param=<name> ... writes one)")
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
def write_csv(path: Path, figure_panels: Sequence[Panel]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for p in figure_panels:
            for method, (_, rows) in p.curves.items():
                for row in rows:
                    w.writerow([p.env, "" if p.R is None else repr(p.R), p.y, method.label,
                                repr(row.x), repr(row.median), repr(row.low), repr(row.high),
                                row.n_seeds])


def draw(path: Path, figure_panels: Sequence[Panel]) -> None:
    try:
        import matplotlib
    except ImportError as err:
        raise PlotError("matplotlib is needed: pip install -e '.[plots]'") from err
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({m for p in figure_panels for m in p.curves})
    colors = {m: f"C{k % 10}" for k, m in enumerate(methods)}
    n = len(figure_panels)
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.8 * nrows), squeeze=False)
    for ax, p in zip(axes.flat, figure_panels, strict=False):
        for method, (group, rows) in p.curves.items():
            if not rows:
                continue
            xs = np.array([r.x for r in rows])
            med, lo, hi = (np.array([getattr(r, k) for r in rows])
                           for k in ("median", "low", "high"))
            label = f"{method.label} ({len(group)} seed{'s' if len(group) > 1 else ''})"
            marker = "o" if len(rows) == 1 else None
            if len(group) > 1:
                draw_band(ax, xs, lo, med, hi, colors[method], label)
                if marker:
                    ax.plot(xs, med, marker, color=colors[method])
            else:
                ax.plot(xs, med, color=colors[method], label=label, lw=1.6, marker=marker)
        ax.set_title(p.title)
        ax.set_xlabel(p.xlabel)
        ax.set_ylabel(p.ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(paths: Sequence[str | Path], ys: Sequence[str] | None = None,
         x: str | None = None, out: str | Path = "curves.png", band: str = "minmax",
         perturb: Sequence[str] | None = None) -> tuple[Path, Path, list[Panel]]:
    """Find the runs under ``paths``, draw them into ``out`` and write the CSV beside it;
    returns both paths and the panels. ``perturb`` (a list, empty for every parameter found):
    the perturbation curves instead of the learning curves. Raises ``PlotError`` for a user
    error."""
    choices = X_CHOICES if perturb is None else PERTURB_X
    x = x or choices[0]
    if x not in choices:
        raise PlotError(f"--x must be one of {', '.join(choices)}"
                        + (" with --perturb" if perturb is not None else "") + f", not {x!r}")
    if perturb is not None and ys:
        raise PlotError("--y picks metrics.csv columns; with --perturb the y is the mean return")
    if band not in ("minmax", "iqr"):
        raise PlotError(f"--band must be minmax or iqr, not {band!r}")
    out = Path(out)
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise PlotError(f"--out {out}: give a .png (or .pdf, .svg) file")
    dirs = find_run_dirs(paths)
    if not dirs:
        raise PlotError("no run directories (config.yaml and metrics.csv) found under "
                        + ", ".join(map(str, paths)))
    runs = [load_run(d) for d in dirs]
    failed = [r for r in runs if r.failed]
    if failed:
        print(f"{PROG}: {len(failed)} failed run(s) (error.txt) left out, e.g. {failed[0].path}",
              file=sys.stderr)
        runs = [r for r in runs if not r.failed]
        if not runs:
            raise PlotError("every run found failed (error.txt)")
    if perturb is not None:
        figure_panels = perturb_panels(runs, perturb, x, band)
    else:
        if ys:
            check_columns(runs, ys)
        x, _ = x_series(runs, x)  # iteration (and a note) where some run lacks x
        figure_panels = panels(runs, ys, x, band)
    figure_panels = [p for p in figure_panels if any(rows for _, rows in p.curves.values())]
    if not figure_panels:
        wanted = ", ".join(ys) if ys else f"{SCORE} or {MC_SCORE}"
        raise PlotError(f"no run logs a value of {wanted}" if perturb is None
                        else "the perturb_<param>.csv files found hold no values")
    out.parent.mkdir(parents=True, exist_ok=True)
    csv_path = out.with_suffix(".csv")
    write_csv(csv_path, figure_panels)
    draw(out, figure_panels)
    return out, csv_path, figure_panels


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not the usage block
        self.exit(2, f"{PROG}: {message} (--help for the usage)\n")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(prog="python -m robust_ac.plot",
                     description="Learning curves of run dirs, one per method with seed bands.")
    parser.add_argument("dirs", nargs="+", help="run dirs or sweep dirs (searched recursively)")
    parser.add_argument("--y", nargs="+", action="extend", metavar="COLUMN",
                        help=f"metrics.csv columns (default: {MC_SCORE} where logged, "
                             f"else {SCORE})")
    parser.add_argument("--x", default=None, choices=X_CHOICES + PERTURB_X,
                        help="iteration (default), env_steps or wall; with --perturb: value "
                             "(default) or factor (over the run's own value)")
    parser.add_argument("--band", default="minmax", choices=("minmax", "iqr"),
                        help="the seed band: min-max (default) or the interquartile range")
    parser.add_argument("--out", default="curves.png", help="the figure (the CSV goes beside)")
    parser.add_argument("--perturb", nargs="*", metavar="PARAM", default=None,
                        help="the runs' perturbation curves (robust_ac.perturb's "
                             "perturb_<PARAM>.csv; no PARAM: every one found) instead; "
                             "after the dirs")
    args = parser.parse_args(argv)
    try:
        out, csv_path, figure_panels = plot(args.dirs, args.y, args.x, args.out, args.band,
                                            args.perturb)
    except PlotError as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 2
    for p in figure_panels:
        for method, (group, rows) in p.curves.items():
            if rows:
                last = rows[-1]
                print(f"{p.title} | {p.y} | {method.label}: {len(group)} seed(s), at "
                      f"{p.x} {last.x:g} median {last.median:.4g} [{last.low:.4g}, "
                      f"{last.high:.4g}]")
    print(f"wrote {out} and {csv_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
