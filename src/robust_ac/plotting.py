"""Collect a sweep's runs, draw the paper's figures and tabulate their final values.

A sweep directory (``python train.py -m ... hydra.sweep.dir=DIR``) holds one run directory
per job, each with the resolved ``config.yaml``, ``metrics.csv`` (the exact worst-case J at
every log step), ``summary.json`` once finished, ``error.txt`` when the job failed and, with
``save_policies=true``, ``policies.npz`` (the input of the paper's Alg. 5 estimate).

A figure has one panel per radius R (the paper's layout) and two rows of bands:

* **paper's band**: around ONE training run (seed 0) per curve, the median and the 5-95
  percentiles of ``repeats`` (30) Alg. 5 estimates of J with ``samples`` (200) samples each
  (``robust_ac.paper_eval``), the protocol of paper §7.1;
* **our band**: the median and 5-95 percentiles over the N training seeds of the exact
  worst-case J (``robust_ac.evaluation``) from ``metrics.csv``.

matplotlib is imported only when drawing (``pip install -e ".[plots]"``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

J_COLUMN = "robust/worst_case_J"
PAPER_CACHE = "paper_eval.npz"
PERCENTILES = (5.0, 50.0, 95.0)


@dataclass
class Run:
    """One job of a sweep, as found on disk."""

    path: Path
    config: dict[str, Any]
    iterations: np.ndarray  # log steps (L,)
    J: np.ndarray  # exact worst-case J at the log steps (L,)
    summary: dict[str, Any] | None  # None: the job did not finish
    error: str | None = None  # the last line of error.txt, for a failed job

    @property
    def finished(self) -> bool:
        return self.summary is not None and self.error is None

    def get(self, key: str) -> Any:
        """A dotted config key (``algo.name``, ``R``, ``model.policy``)."""
        node: Any = self.config
        for part in key.split("."):
            node = node[part]
        return node


@dataclass
class FigureSpec:
    """What a figure shows: panels (one per value of ``panel_key``), curves (``series_key``)."""

    name: str  # fig1 ... the experiment config configs/experiment/<experiment>.yaml
    title: str
    panels: Sequence[float]  # the R values, one panel each
    series: dict[Any, str]  # series value -> legend label, in drawing order
    series_key: str = "algo.name"
    panel_key: str = "R"
    experiment: str | None = None  # defaults to name
    variants: Sequence[str | None] = (None,)  # env.reward variants (Garnet: paper, random)
    kind: str = "pg"  # pg | ac (which budget of scripts/reproduce.py applies)
    seeds_note: str = "training seeds"  # what the seeds vary (PG: the Garnet instance)
    seeds_caption: str = ""  # a caption remark on the seeds
    overrides: Sequence[str] = field(default_factory=tuple)  # extra CLI overrides
    xscale: str = "linear"  # linear | symlog (fast early transients, e.g. exact PG)

    @property
    def config_name(self) -> str:
        return self.experiment or self.name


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


def load_run(path: Path) -> Run | None:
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
    return value == target


def select(runs: Iterable[Run], **keys: Any) -> list[Run]:
    """Finished runs whose dotted config keys (``__`` for ``.``) equal the given values."""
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
    """``(iterations, p5, median, p95)`` of the exact J over the runs' seeds.

    Runs are cut to their common length (a job that logged fewer steps shortens the band).
    """
    L = min(r.J.size for r in runs)
    curves = np.stack([r.J[:L] for r in runs])
    lo, med, hi = percentile_band(curves)
    return runs[0].iterations[:L], lo, med, hi


def load_mdp(run_dir: str | Path) -> Any:
    """The ``TabularMDP`` a run trained on (its ``mdp.npz``)."""
    from robust_ac.mdp import TabularMDP

    with np.load(Path(run_dir) / "mdp.npz") as d:
        return TabularMDP(d["P"], d["r"], float(d["gamma"]), d["rho"])


def paper_band_for_run(run_dir: str | Path, samples: int, repeats: int, seed: int = 0,
                       sigma: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """``(iterations (L,), estimates (L, repeats))``: Alg. 5 estimates of J for the policy
    saved at every log step of the run (cached in the run dir as ``paper_eval.npz``)."""
    import torch

    from robust_ac.paper_eval import load_policies, paper_estimates

    run_dir = Path(run_dir)
    cache = run_dir / PAPER_CACHE
    if cache.exists():
        with np.load(cache) as d:
            if (int(d["samples"]), int(d["repeats"]), int(d["seed"])) == (samples, repeats,
                                                                         seed):
                return d["iterations"], d["estimates"]
    torch.set_num_threads(1)
    iters, policies = load_policies(run_dir / "policies.npz")
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    est = paper_estimates(load_mdp(run_dir), torch.as_tensor(policies), float(config["R"]),
                          sigma=sigma, samples=samples, repeats=repeats, seed=seed).numpy()
    np.savez(cache, iterations=iters, estimates=est, samples=samples, repeats=repeats,
             seed=seed)
    return iters, est


def paper_targets(spec: FigureSpec, runs: Sequence[Run]) -> list[Path]:
    """The run dirs whose policies the paper's band needs: seed 0 of every (panel, series)."""
    out = []
    for R in spec.panels:
        for value in spec.series:
            group = select(runs, **{spec.panel_key: R, spec.series_key.replace(".", "__"):
                                    value})
            if group and (group[0].path / "policies.npz").exists():
                out.append(group[0].path)
    return out


def compute_paper_bands(targets: Sequence[Path], samples: int, repeats: int,
                        n_jobs: int = 1) -> dict[Path, tuple[np.ndarray, np.ndarray]]:
    """``paper_band_for_run`` for every target, in ``n_jobs`` processes (joblib)."""
    if n_jobs > 1 and len(targets) > 1:
        from joblib import Parallel, delayed

        results = Parallel(n_jobs=n_jobs)(
            delayed(paper_band_for_run)(t, samples, repeats) for t in targets)
    else:
        results = [paper_band_for_run(t, samples, repeats) for t in targets]
    return dict(zip(targets, results, strict=True))


def _fmt_R(R: float) -> str:
    return f"{float(R):g}"


def plot_figure(spec: FigureSpec, runs: Sequence[Run], out_png: str | Path,
                paper: dict[Path, tuple[np.ndarray, np.ndarray]] | None = None,
                variant: str | None = None, samples: int = 200, repeats: int = 30) -> Path:
    """Draw the figure: one column per R; row 1 the paper's band (when ``paper`` has it),
    row 2 ours. Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = ["paper", "ours"] if paper else ["ours"]
    ncol = len(spec.panels)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(4.2 * ncol, 3.4 * len(rows) + 0.9),
                             squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    n_seeds = 0
    for j, R in enumerate(spec.panels):
        J_star = []
        for k, (value, label) in enumerate(spec.series.items()):
            group = select(runs, **{spec.panel_key: R,
                                    spec.series_key.replace(".", "__"): value})
            if not group:
                continue
            color = colors[k % len(colors)]
            n_seeds = max(n_seeds, len(group))
            J_star += [r.summary["J_star"] for r in group]
            for i, row in enumerate(rows):
                ax = axes[i][j]
                if row == "ours":
                    it, lo, med, hi = seed_band(group)
                elif group[0].path in paper:
                    it, est = paper[group[0].path]
                    lo, med, hi = percentile_band(est, axis=1)
                else:
                    continue
                ax.plot(it, med, color=color, label=label, lw=1.6)
                ax.fill_between(it, lo, hi, color=color, alpha=0.2, lw=0)
        for i, row in enumerate(rows):
            ax = axes[i][j]
            if J_star and row == "ours":
                ax.axhline(float(np.median(J_star)), color="k", ls="--", lw=0.8,
                           label="J* (robust optimum)")
            ax.set_title(f"R = {_fmt_R(R)}")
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
    caption = []
    if paper:
        caption.append(f"Top: the paper's band - median and 5-95% of {repeats} estimates of J "
                       f"by robust TD (Alg. 5, {samples} samples each) around one training "
                       "run (seed 0).")
    remark = f" ({spec.seeds_caption})" if spec.seeds_caption else ""
    caption.append(f"{'Bottom' if paper else 'Band'}: ours - median and 5-95% of the exact "
                   f"worst-case J over {n_seeds} {spec.seeds_note}{remark}; dashed: J* "
                   "(median).")
    fig.text(0.5, 0.01, "\n".join(caption), ha="center", va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.1 if len(rows) == 2 else 0.14, 1, 0.95))
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def final_rows(spec: FigureSpec, runs: Sequence[Run],
               paper: dict[Path, tuple[np.ndarray, np.ndarray]] | None = None
               ) -> list[dict[str, Any]]:
    """Per (R, series): final exact worst-case J (median, p5, p95), J*, normalized score and,
    with ``paper``, the paper's Alg. 5 estimate of the seed-0 run's final policy."""
    rows = []
    for R in spec.panels:
        for value, label in spec.series.items():
            group = select(runs, **{spec.panel_key: R,
                                    spec.series_key.replace(".", "__"): value})
            if not group:
                continue
            J = np.array([r.summary["worst_case_J"] for r in group])
            nominal = np.array([r.summary["nominal_J"] for r in group])
            J_star = np.array([r.summary["J_star"] for r in group])
            score = np.array([r.summary["normalized_score"] for r in group])
            wall = np.array([r.summary["wall_s"] for r in group])
            lo, med, hi = np.percentile(J, PERCENTILES)
            it, _lo, early_med, _hi = seed_band(group)
            k = int(np.argmin(np.abs(it - it[-1] / 10)))  # the log step nearest T/10
            est = (paper or {}).get(group[0].path)
            p_lo, p_med, p_hi = (np.percentile(est[1][-1], PERCENTILES) if est is not None
                                 else (math.nan,) * 3)
            rows.append({"paper_median": float(p_med), "paper_p5": float(p_lo),
                         "paper_p95": float(p_hi), "R": float(R), "series": label,
                         "n": len(group), "J_median": med, "early_iteration": int(it[k]),
                         "early_J_median": float(early_med[k]),
                         "J_p5": lo, "J_p95": hi, "nominal_J_median": float(np.median(nominal)),
                         "J_star_median": float(np.median(J_star)),
                         "score_median": float(np.median(score)),
                         "iterations": int(group[0].summary["iterations"]),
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
        f"| {_fmt_R(r['R'])} | {r['series']} | {r['n']} | {r['J_median']:.4f} "
        f"[{r['J_p5']:.4f}, {r['J_p95']:.4f}] | {r['nominal_J_median']:.4f} | "
        f"{r['J_star_median']:.4f} | {r['score_median']:.3f} | "
        f"{r['early_J_median']:.4f} (t={r['early_iteration']}) | {paper(r)} | "
        f"{r['iterations']} | {r['run_wall_s_median']:.1f} |\n" for r in rows)
    return head + body


def is_png(path: str | Path) -> bool:
    """Whether ``path`` starts with the PNG signature."""
    with Path(path).open("rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"
