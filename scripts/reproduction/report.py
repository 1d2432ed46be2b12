"""A figure's plot and table from its sweep (``robust_ac.run_dir`` runs, Alg. 5 bands).

A figure has one panel per radius R (the paper's layout) and two rows of bands:

* **paper's band**: around ONE training run (seed 0) per curve, the median and the 5-95
  percentiles of ``repeats`` (30) Alg. 5 estimates of J with ``samples`` (200) samples each
  (``robust_ac.paper_eval``), the protocol of paper §7.1;
* **our band**: the median and 5-95 percentiles over the N training seeds of the exact
  worst-case J (``robust_ac.evaluation``) from ``metrics.csv``.

matplotlib is imported only when drawing (``pip install -e ".[plots]"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.figures import draw_band
from robust_ac.report import PERCENTILES, percentile_band, seed_band, select
from robust_ac.run_dir import Run

from .figures import FigureSpec

Bands = dict[Path, tuple[np.ndarray, np.ndarray]]  # run dir -> (iterations, estimates (L, k))


def group(spec: FigureSpec, runs: Sequence[Run], R: float, value: Any) -> list[Run]:
    """The finished runs of one curve (panel ``R``, series ``value``), sorted by seed."""
    return select(runs, **{spec.panel_key: R, spec.series_key.replace(".", "__"): value})


def paper_targets(spec: FigureSpec, runs: Sequence[Run]) -> list[Path]:
    """The run dirs whose policies the paper's band needs: seed 0 of every (panel, series)."""
    out = []
    for R in spec.panels:
        for value in spec.series:
            runs_ = group(spec, runs, R, value)
            if runs_ and (runs_[0].path / "policies.npz").exists():
                out.append(runs_[0].path)
    return out


def fmt_R(R: float) -> str:
    return f"{float(R):g}"


def _caption(spec: FigureSpec, paper: bool, n_seeds: int, samples: int, repeats: int) -> str:
    lines = []
    if paper:
        lines.append(f"Top: the paper's band - median and 5-95% of {repeats} estimates of J "
                     f"by robust TD (Alg. 5, {samples} samples each) around one training "
                     "run (seed 0).")
    remark = f" ({spec.seeds_caption})" if spec.seeds_caption else ""
    lines.append(f"{'Bottom' if paper else 'Band'}: ours - median and 5-95% of the exact "
                 f"worst-case J over {n_seeds} {spec.seeds_note}{remark}; dashed: J* "
                 "(median).")
    return "\n".join(lines)


def plot_figure(spec: FigureSpec, runs: Sequence[Run], out_png: str | Path,
                paper: Bands | None = None, variant: str | None = None, samples: int = 200,
                repeats: int = 30) -> Path:
    """Draw the figure: one column per R; row 1 the paper's band (when ``paper`` has it),
    row 2 ours. Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bands: Bands = paper or {}
    rows = ["paper", "ours"] if bands else ["ours"]
    ncol = len(spec.panels)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(4.2 * ncol, 3.4 * len(rows) + 0.9),
                             squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    n_seeds = 0
    for j, R in enumerate(spec.panels):
        J_star: list[float] = []
        for k, (value, label) in enumerate(spec.series.items()):
            curve = group(spec, runs, R, value)
            if not curve:
                continue
            color = colors[k % len(colors)]
            n_seeds = max(n_seeds, len(curve))
            J_star += [r.result["J_star"] for r in curve]
            for i, row in enumerate(rows):
                if row == "ours":
                    it, lo, med, hi = seed_band(curve)
                elif curve[0].path in bands:
                    it, est = bands[curve[0].path]
                    lo, med, hi = percentile_band(est, axis=1)
                else:
                    continue
                draw_band(axes[i][j], it, lo, med, hi, color, label)
        for i, row in enumerate(rows):
            ax = axes[i][j]
            if J_star and row == "ours":
                ax.axhline(float(np.median(J_star)), color="k", ls="--", lw=0.8,
                           label="J* (robust optimum)")
            ax.set_title(f"R = {fmt_R(R)}")
            ax.set_xlabel("iteration" + (" (symlog scale)" if spec.xscale == "symlog"
                                         else ""))
            if spec.xscale == "symlog":
                ax.set_xscale("symlog", linthresh=10)
                ax.set_xlim(left=0)
            ax.grid(alpha=0.3)
        axes[0][j].legend(fontsize=7, loc="lower right")
    ylabels = {"paper": f"Alg. 5 estimate of J\n({repeats} x {samples} samples, seed 0)",
               "ours": f"exact worst-case J\n(over {n_seeds} {spec.seeds_note})"}
    for i, row in enumerate(rows):
        axes[i][0].set_ylabel(ylabels[row], fontsize=8)
    reward = f", env.reward={variant}" if variant else ""
    fig.suptitle(f"{spec.title}{reward}", fontsize=10)
    fig.text(0.5, 0.01, _caption(spec, bool(bands), n_seeds, samples, repeats), ha="center",
             va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.1 if len(rows) == 2 else 0.14, 1, 0.95))
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def final_rows(spec: FigureSpec, runs: Sequence[Run], paper: Bands | None = None
               ) -> list[dict[str, Any]]:
    """Per (R, series): final exact worst-case J (median, p5, p95), J*, normalized score and,
    with ``paper``, the paper's Alg. 5 estimate of the seed-0 run's final policy."""
    rows = []
    for R in spec.panels:
        for value, label in spec.series.items():
            curve = group(spec, runs, R, value)
            if not curve:
                continue
            summaries = [r.result for r in curve]
            J = np.array([s["worst_case_J"] for s in summaries])
            nominal = np.array([s["nominal_J"] for s in summaries])
            J_star = np.array([s["J_star"] for s in summaries])
            score = np.array([s["normalized_score"] for s in summaries])
            wall = np.array([s["wall_s"] for s in summaries])
            lo, med, hi = np.percentile(J, PERCENTILES)
            it, _lo, early_med, _hi = seed_band(curve)
            k = int(np.argmin(np.abs(it - it[-1] / 10)))  # the log step nearest T/10
            est = (paper or {}).get(curve[0].path)
            p_lo, p_med, p_hi = (np.percentile(est[1][-1], PERCENTILES) if est is not None
                                 else (math.nan,) * 3)
            rows.append({"paper_median": float(p_med), "paper_p5": float(p_lo),
                         "paper_p95": float(p_hi), "R": float(R), "series": label,
                         "n": len(curve), "J_median": med, "early_iteration": int(it[k]),
                         "early_J_median": float(early_med[k]),
                         "J_p5": lo, "J_p95": hi, "nominal_J_median": float(np.median(nominal)),
                         "J_star_median": float(np.median(J_star)),
                         "score_median": float(np.median(score)),
                         "iterations": int(summaries[0]["iterations"]),
                         "run_wall_s_median": float(np.median(wall))})
    return rows


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of ``final_rows`` as a markdown table."""
    head = ("| R | algorithm | runs | final worst-case J (exact): median [5%, 95%] | "
            "nominal J (median) | J* (median) | normalized score (median) | worst-case J at "
            "T/10 (median) | paper's Alg. 5 estimate, seed 0: median [5%, 95%] | "
            "iterations T | s/run |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n")

    def paper(r: dict[str, Any]) -> str:
        if not math.isfinite(r.get("paper_median", math.nan)):
            return "-"
        return f"{r['paper_median']:.3f} [{r['paper_p5']:.3f}, {r['paper_p95']:.3f}]"

    body = "".join(
        f"| {fmt_R(r['R'])} | {r['series']} | {r['n']} | {r['J_median']:.4f} "
        f"[{r['J_p5']:.4f}, {r['J_p95']:.4f}] | {r['nominal_J_median']:.4f} | "
        f"{r['J_star_median']:.4f} | {r['score_median']:.3f} | "
        f"{r['early_J_median']:.4f} (t={r['early_iteration']}) | {paper(r)} | "
        f"{r['iterations']} | {r['run_wall_s_median']:.1f} |\n" for r in rows)
    return head + body
