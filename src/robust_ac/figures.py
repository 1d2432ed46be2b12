"""The figures: a sweep's curves, a 2-D grid's heat maps, the learning-curve panels.

matplotlib (``pip install -e ".[plots]"``) is imported inside each function, with the Agg
backend; ``draw_band`` draws on an axis the caller made. ``plot_run`` is one run's return
(± one std) and worst-case J against the values of a parameter, ``plot_runs`` the median and
5-95 % band per method of several runs, ``plot_grid`` the heat maps of a 2-D grid (the
nominal point marked ``x`` where it lies in the grid; ``draw_heatmap`` one map) and
``draw_panels`` the panels of ``robust_ac.curves`` (curves and heat maps).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.curves import GridPanel, Panel, PlotError, nominal_inside
from robust_ac.evaluation import perturbed
from robust_ac.evaluation.sweep import Sweep
from robust_ac.report import band, group_by_method, method_label


def draw_band(ax: Any, x: np.ndarray, lo: np.ndarray, med: np.ndarray, hi: np.ndarray,
              color: str, label: str) -> None:
    """The median as a line and the ``[lo, hi]`` band shaded, on a matplotlib axis."""
    ax.plot(x, med, color=color, label=label, lw=1.6)
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)


def is_png(path: str | Path) -> bool:
    """Whether ``path`` starts with the PNG signature."""
    with Path(path).open("rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------- sweeps
def _axis_label(result: Sweep) -> str:
    return (f"{result.param} (x its trained value {result.nominal:g})" if result.scale
            else result.param)


def _axes(plt: Any, with_J: bool) -> tuple[Any, list[Any]]:
    if with_J:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.4))
        return fig, [a1, a2]
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    return fig, [ax]


def plot_run(result: Sweep, path: str | Path) -> None:
    """The mean return and a ± one std band against the values, the run's value marked;
    beside it, where computed, the worst-case J and its interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, m, s = result.x, result.mean, result.std
    fig, axes = _axes(plt, result.J is not None)
    ax = axes[0]
    ax.plot(x, m, color="C0", marker="o", ms=3, lw=1.6,
            label=f"mean over {result.returns.shape[1]} episodes")
    ax.fill_between(x, m - s, m + s, color="C0", alpha=0.2, lw=0, label="± one std")
    ax.set_ylabel("undiscounted return")
    if result.J is not None:
        assert result.J_low is not None and result.J_high is not None
        axes[1].plot(x, result.J, color="C3", marker="o", ms=3, lw=1.6,
                     label="worst-case J (Monte Carlo)")
        axes[1].fill_between(x, result.J_low, result.J_high, color="C3", alpha=0.2, lw=0,
                             label="its interval")
        axes[1].set_ylabel(f"worst-case J at R = {result.R:g}")
    for a in axes:
        a.axvline(1.0 if result.scale else result.nominal, color="grey", ls=":", lw=1,
                  label="trained value")
        a.set_xlabel(_axis_label(result))
        a.legend(fontsize=7)
    axes[0].set_title(f"{result.env_id}: {result.run.name if result.run else ''}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_runs(results: Sequence[Sweep], path: str | Path) -> None:
    """One curve per method (algo, train R): the median over its seeds of the mean return
    and their 5-95 % band, a legend naming the methods; beside it, where computed, the same
    for the worst-case J."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = results[0]
    with_J = all(r.J is not None for r in results)
    fig, axes = _axes(plt, with_J)
    for k, (method, runs) in enumerate(group_by_method(results).items()):
        color = f"C{k % 10}"
        label = method_label(method, len(runs))
        for a, what in zip(axes, ["mean", "J"], strict=False):
            lo, med, hi = band(runs, what)
            a.plot(runs[0].x, med, color=color, marker="o", ms=3, lw=1.6, label=label)
            a.fill_between(runs[0].x, lo, hi, color=color, alpha=0.2, lw=0)
    axes[0].set_ylabel(f"mean return ({first.returns.shape[1]} episodes)")
    if with_J:
        axes[1].set_ylabel(f"worst-case J at R = {first.R:g}")
    for a in axes:
        if first.scale or len({r.nominal for r in results}) == 1:
            a.axvline(1.0 if first.scale else first.nominal, color="grey", ls=":", lw=1,
                      label="trained value")
        a.set_xlabel(_axis_label(first))
        a.legend(fontsize=7, title="median, 5-95 % over seeds", title_fontsize=7)
    axes[0].set_title(f"{first.env_id}: {first.param}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def draw_heatmap(fig: Any, ax: Any, values: np.ndarray, axes: Mapping[str, Sequence[float]],
                 label: str, nominal: Mapping[str, float] | None = None) -> None:
    """``values`` (rows: the first name's values, columns: the second's) as a heat map, each
    cell centred on its point; the nominal point marked ``x`` where it lies in the grid."""
    a, b = axes
    im = ax.pcolormesh(np.asarray(axes[b]), np.asarray(axes[a]), values, shading="nearest",
                       cmap="viridis")
    fig.colorbar(im, ax=ax, label=label)
    if nominal is not None and all(k in nominal for k in axes) and nominal_inside(nominal,
                                                                                 axes):
        ax.plot([nominal[b]], [nominal[a]], "x", color="red", ms=9, mew=2, label="nominal")
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel(b)
    ax.set_ylabel(a)


def plot_grid(res: perturbed.GridResult, mode: str, path: str | Path, title: str,
              nominal: Mapping[str, float] | None = None) -> None:
    """Heat maps of the mean return (and, where computed, the worst-case J) over the grid,
    the nominal point marked where it is in the grid (``title``: ``curves.grid_title``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    maps = [(res.table(mode), f"{mode} return")]
    if res.worst_case is not None:
        maps.append((res.J.reshape(res.grid.shape), f"worst-case J at R = {res.R:g}"))
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 4.2), squeeze=False)
    for ax, (values, label) in zip(axes[0], maps, strict=True):
        draw_heatmap(fig, ax, values, res.grid.axes, label, nominal)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(path, dpi=120)
    plt.close(fig)



# ---------------------------------------------------------------------------- panels
def draw_panels(path: Path, figure_panels: Sequence[Panel | GridPanel]) -> None:
    """The panels of ``robust_ac.curves`` into one figure, a heat map for a ``GridPanel``
    (``PlotError`` without matplotlib)."""
    try:
        import matplotlib
    except ImportError as err:
        raise PlotError("matplotlib is needed: pip install -e '.[plots]'") from err
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({m for p in figure_panels if isinstance(p, Panel) for m in p.curves})
    colors = {m: f"C{k % 10}" for k, m in enumerate(methods)}
    n = len(figure_panels)
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.8 * nrows), squeeze=False)
    for ax, p in zip(axes.flat, figure_panels, strict=False):
        if isinstance(p, GridPanel):
            draw_heatmap(fig, ax, p.median, p.axes, p.y.replace("_", " ").replace("mean",
                         "mean return"), p.nominal)
            ax.set_title(p.title, fontsize=8)
            continue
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



__all__ = ["draw_band", "draw_heatmap", "draw_panels", "is_png", "plot_grid", "plot_run",
           "plot_runs"]
