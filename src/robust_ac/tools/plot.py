"""Learning curves of your own runs, one per method with a band over the seeds.

    python -m robust_ac.tools.plot <run or sweep dirs...> [--y COLUMN ...]
                             [--x iteration|env_steps|wall] [--band minmax|iqr] [--out FILE.png]
    python -m robust_ac.tools.plot <run or sweep dirs...> --perturb [PARAM ...] [--x value|factor]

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
``python -m robust_ac.tools.perturb`` wrote into each run dir (every parameter found, or the ones
named): one panel per env and parameter, per method the median over its seeds of the mean
return at each value, with the same band; ``--x factor``: against the value over the run's own.
A 2-D grid's ``perturb_<a>_<b>.csv`` (``--perturb <a>_<b>`` names it) is a heat map per method:
the median over its seeds of each point's mean return, titled with the env, the method
(algo, train_R), R and the uncertainty set (R-contamination); the nominal point is marked
``x``, or the title says it lies outside the grid (Hopper's torso mass 3.67 kg is outside
M2TD3's 0.1-3.0 box). Its numbers go to ``<out>_grid.csv`` (``env, R, grid, method, a,
a_value, b, b_value, median, low, high, n_seeds``).

Writes the figure (``--out``, default ``curves.png``) and the plotted numbers next to it as CSV
(``curves.csv``: ``env, R, y, method, x, median, low, high, n_seeds``; ``R`` is empty where the
panel is not split by it). A failed run (``error.txt``) is left out with a note. Errors (no run
dirs, an unknown column, ...) are one line on stderr and exit status 2.

The panels and bands are ``robust_ac.curves``', the figure ``robust_ac.figures``'; runs are
read through ``robust_ac.run_dir``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from robust_ac.curves import (
    MC_SCORE,
    PERTURB_X,
    PROG,
    SCORE,
    X_CHOICES,
    GridPanel,
    Panel,
    PlotError,
    check_columns,
    load_run_curves,
    panels,
    perturb_panels,
    write_curves_csv,
    write_grid_csv,
    x_series,
)
from robust_ac.figures import draw_panels
from robust_ac.run_dir import RunDirError, find_run_dirs


def plot(paths: Sequence[str | Path], ys: Sequence[str] | None = None,
         x: str | None = None, out: str | Path = "curves.png", band: str = "minmax",
         perturb: Sequence[str] | None = None
         ) -> tuple[Path, Path, list[Panel | GridPanel]]:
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
    try:
        dirs = find_run_dirs(paths)
    except RunDirError as err:
        raise PlotError(str(err)) from err
    if not dirs:
        raise PlotError("no run directories (config.yaml and metrics.csv) found under "
                        + ", ".join(map(str, paths)))
    runs = [load_run_curves(d) for d in dirs]
    failed = [r for r in runs if r.failed]
    if failed:
        print(f"{PROG}: {len(failed)} failed run(s) (error.txt) left out, e.g. {failed[0].path}",
              file=sys.stderr)
        runs = [r for r in runs if not r.failed]
        if not runs:
            raise PlotError("every run found failed (error.txt)")
    figure_panels: list[Panel | GridPanel]
    if perturb is not None:
        figure_panels = perturb_panels(runs, perturb, x, band)
    else:
        if ys:
            check_columns(runs, ys)
        x, _ = x_series(runs, x)  # iteration (and a note) where some run lacks x
        figure_panels = list(panels(runs, ys, x, band))
    figure_panels = [p for p in figure_panels if isinstance(p, GridPanel)
                     or any(rows for _, rows in p.curves.values())]
    if not figure_panels:
        wanted = ", ".join(ys) if ys else f"{SCORE} or {MC_SCORE}"
        raise PlotError(f"no run logs a value of {wanted}" if perturb is None
                        else "the perturb_<param>.csv files found hold no values")
    out.parent.mkdir(parents=True, exist_ok=True)
    csv_path = out.with_suffix(".csv")
    write_curves_csv(csv_path, figure_panels)
    _write_grids(out, figure_panels)
    draw_panels(out, figure_panels)
    return out, csv_path, figure_panels


def _write_grids(out: Path, figure_panels: Sequence[Panel | GridPanel]) -> None:
    """The heat maps' numbers into ``<out>_grid.csv``, where there are any."""
    grid_panels = [p for p in figure_panels if isinstance(p, GridPanel)]
    if grid_panels:
        write_grid_csv(out.with_name(f"{out.stem}_grid.csv"), grid_panels)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not the usage block
        self.exit(2, f"{PROG}: {message} (--help for the usage)\n")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(prog="python -m robust_ac.tools.plot",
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
                        help="the runs' perturbation curves (robust_ac.tools.perturb's "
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
        if isinstance(p, GridPanel):
            print(f"{p.grid} | {p.title.replace(chr(10), ' | ')} | grid mean "
                  f"{float(p.median.mean()):.4g}, lowest {float(p.median.min()):.4g}")
            continue
        for method, (group, rows) in p.curves.items():
            if rows:
                last = rows[-1]
                print(f"{p.title} | {p.y} | {method.label}: {len(group)} seed(s), at "
                      f"{p.x} {last.x:g} median {last.median:.4g} [{last.low:.4g}, "
                      f"{last.high:.4g}]")
    grids = out.with_name(f"{out.stem}_grid.csv")
    extra = f" and {grids}" if any(isinstance(p, GridPanel) for p in figure_panels) else ""
    print(f"wrote {out} and {csv_path}{extra}")
    return 0


__all__ = ["PlotError", "main", "plot"]

if __name__ == "__main__":
    raise SystemExit(main())
