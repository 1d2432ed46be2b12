"""Writers of perturbation-sweep results, their grouping by method and the seed bands.

A run's sweep (``robust_ac.evaluation.sweep.Sweep``) goes to ``perturb_<param>.csv`` (columns
value, mean, std, episodes, factor; then R, worst_case_J, worst_case_J_low,
worst_case_J_high where computed) and ``perturb_<param>.json`` (the same, with the run's
method). Several runs are grouped by method (``algo.name`` and ``algo.train_R``; seeds differ
within a method) into the median over the runs with its 5-95 % band: ``write_band_csv`` and
``write_band_json``. A 2-D grid's result goes to ``perturb_<a>_<b>.csv`` / ``.json``
(``write_grid``). ``sweep_table`` and ``grid_table`` are the printed summaries. The figures
are ``robust_ac.figures``'.

The bands over a sweep directory's runs (``robust_ac.run_dir.Run``: the worst-case J at each
log step) are here too: ``select`` picks finished runs by config keys, ``seed_band`` gives the
median and 5-95 percentiles of J over their seeds.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.evaluation import perturbed
from robust_ac.evaluation.sweep import Prepared, Sweep
from robust_ac.run_dir import Run

PERCENTILES = (5.0, 50.0, 95.0)


# ---------------------------------------------------------------------------- output
def _f(x: float) -> str:
    return repr(float(x))


def write_csv(result: Sweep, path: str | Path) -> None:
    """``value, mean, std, episodes, factor`` per value, and where computed ``R,
    worst_case_J, worst_case_J_low, worst_case_J_high``."""
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        head = ["value", "mean", "std", "episodes", "factor"]
        if result.J is not None:
            head += ["R", "worst_case_J", "worst_case_J_low", "worst_case_J_high"]
        w.writerow(head)
        for i, (v, m, s, r) in enumerate(zip(result.values, result.mean, result.std,
                                             result.factors, strict=True)):
            row = [_f(v), _f(m), _f(s), result.returns.shape[1], _f(r)]
            if result.J is not None:
                assert result.J_low is not None and result.J_high is not None
                row += [_f(result.R or 0.0), _f(result.J[i]), _f(result.J_low[i]),
                        _f(result.J_high[i])]
            w.writerow(row)


def json_number(x: float) -> float | None:
    """``x`` as a float, ``None`` where it is not finite (JSON has no inf or nan)."""
    return float(x) if math.isfinite(float(x)) else None


def sweep_record(result: Sweep) -> dict[str, Any]:
    """One run's results as a JSON-ready dict (non-finite numbers as null)."""
    points = []
    for i in range(len(result.values)):
        point: dict[str, Any] = {
            "value": float(result.values[i]), "factor": float(result.factors[i]),
            "mean": json_number(result.mean[i]), "std": json_number(result.std[i])}
        if result.J is not None:
            assert result.J_low is not None and result.J_high is not None
            point.update(worst_case_J=json_number(result.J[i]),
                         worst_case_J_low=json_number(result.J_low[i]),
                         worst_case_J_high=json_number(result.J_high[i]))
        points.append(point)
    return {"run": str(result.run) if result.run else None, "env": result.env_id,
            "param": result.param, "trained_value": result.nominal, "scale": result.scale,
            "episodes": int(result.returns.shape[1]), "deterministic": result.deterministic,
            "algo": result.algo, "train_R": json_number(result.train_R), "R": result.R,
            "points": points}


def write_json(result: Sweep, path: str | Path) -> None:
    Path(path).write_text(json.dumps(sweep_record(result), indent=1) + "\n")


def group_by_method(results: Sequence[Sweep]) -> dict[tuple[str, float], list[Sweep]]:
    """The runs grouped by method ``(algo name, train R)`` (seeds differ within a group), in
    the order each method first appears; train R compared to 12 digits."""
    groups: dict[tuple[str, float], list[Sweep]] = {}
    for r in results:
        key = (r.algo, r.train_R if math.isnan(r.train_R) else round(r.train_R, 12))
        match = next((k for k in groups if k[0] == key[0] and (
            k[1] == key[1] or (math.isnan(k[1]) and math.isnan(key[1])))), key)
        groups.setdefault(match, []).append(r)
    return groups


def method_label(method: tuple[str, float], runs: int) -> str:
    algo, train_R = method
    R = "?" if math.isnan(train_R) else f"{train_R:g}"
    return f"{algo}, train R = {R} ({runs} seed{'s' if runs != 1 else ''})"


def band(results: Sequence[Sweep], what: str = "mean"
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p5, median, p95)`` over runs of each run's mean return (``what="J"``: of its
    worst-case J), per value."""
    rows = np.stack([r.mean if what == "mean" else r.J for r in results])  # type: ignore[misc]
    lo, med, hi = np.percentile(rows, PERCENTILES, axis=0)
    return lo, med, hi


def write_band_csv(results: Sequence[Sweep], path: str | Path) -> None:
    """Per method (algo, train R) and value: ``algo, train_R, factor | value, median, p5,
    p95, runs`` of the runs' mean returns, and where computed ``J_median, J_p5, J_p95`` of
    their worst-case J."""
    with_J = all(r.J is not None for r in results)
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        head = ["algo", "train_R", "factor" if results[0].scale else "value", "median", "p5",
                "p95", "runs"]
        w.writerow(head + (["J_median", "J_p5", "J_p95"] if with_J else []))
        for (algo, train_R), runs in group_by_method(results).items():
            lo, med, hi = band(runs)
            J = band(runs, "J") if with_J else None
            for i, x in enumerate(runs[0].x):
                row = [algo, _f(train_R), _f(x), _f(med[i]), _f(lo[i]), _f(hi[i]), len(runs)]
                if J is not None:
                    row += [_f(J[1][i]), _f(J[0][i]), _f(J[2][i])]
                w.writerow(row)


def write_band_json(results: Sequence[Sweep], path: str | Path) -> None:
    """The per-method bands and every run's record, as JSON."""
    with_J = all(r.J is not None for r in results)
    methods = []
    for method, runs in group_by_method(results).items():
        lo, med, hi = band(runs)
        entry: dict[str, Any] = {
            "algo": method[0], "train_R": json_number(method[1]),
            "runs": [str(r.run) for r in runs], "x": [float(x) for x in runs[0].x],
            "median": med.tolist(), "p5": lo.tolist(), "p95": hi.tolist()}
        if with_J:
            jlo, jmed, jhi = band(runs, "J")
            entry.update(J_median=jmed.tolist(), J_p5=jlo.tolist(), J_p95=jhi.tolist())
        methods.append(entry)
    first = results[0]
    Path(path).write_text(json.dumps(
        {"env": first.env_id, "param": first.param, "scale": first.scale, "R": first.R,
         "methods": methods, "runs": [sweep_record(r) for r in results]}, indent=1) + "\n")



# ---------------------------------------------------------------------------- tables
def sweep_table(result: Sweep) -> str:
    """A short table of one run's results."""
    head = (f"{result.run}  ({result.env_id}, {result.param}, trained at {result.nominal:g}; "
            f"{result.algo}, train R = {result.train_R:g})")
    rows = []
    for i, (v, f, m, s) in enumerate(zip(result.values, result.factors, result.mean,
                                         result.std, strict=True)):
        row = f"  {result.param}={v:<10.6g} x{f:<6.3g} return {m:10.4g} ± {s:<8.3g}"
        if result.J is not None and result.J_low is not None and result.J_high is not None:
            row += (f" worst-case J (R = {result.R:g}) {result.J[i]:10.4g} "
                    f"[{result.J_low[i]:.4g}, {result.J_high[i]:.4g}]")
        rows.append(row.rstrip())
    return "\n".join([head, *rows])



# ---------------------------------------------------------------------------- 2-D grids
def grid_record(res: perturbed.GridResult, prepared: Prepared, axes: dict[str, list[float]],
                episodes: int, mode: str) -> dict[str, Any]:
    """A run's 2-D grid result as a JSON-ready dict: the run, env, axes and nominal values,
    the grid's summary (average, worst case) and every point."""
    env, rc = prepared.env, prepared.config
    return {"run": str(prepared.run), "env": str(getattr(env, "name", "?")),
            "axes": axes, "nominal": {k: env.params[k] for k in axes},
            "episodes": episodes, "R": prepared.R,
            "algo": rc.algo if rc is not None else "?", "summary": res.summary(mode),
            "points": [{k: json_number(v) for k, v in r.items()} for r in res.rows()]}


def write_grid(res: perturbed.GridResult, record: dict[str, Any], stem: Path) -> list[Path]:
    """``<stem>.csv`` (one row per point) and ``<stem>.json`` (``record``); their paths."""
    rows = res.rows()
    with stem.with_suffix(".csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    stem.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    return [stem.with_suffix(".csv"), stem.with_suffix(".json")]


def grid_table(res: perturbed.GridResult, mode: str, record: dict[str, Any]) -> str:
    """The grid's table of mean returns, its average and its worst case."""
    a, b = res.grid.names
    table = res.table(mode)
    head = f"{record['run']}  ({record['env']}, {record['algo']}; {mode} return, rows {a}, " \
           f"columns {b})"
    lines = [head, "  " + " " * 10 + "".join(f"{v:>9.3g}" for v in res.grid.axes[b])]
    for v, row in zip(res.grid.axes[a], table, strict=True):
        lines.append(f"  {v:<10.4g}" + "".join(f"{x:>9.4g}" for x in row))
    s = record["summary"]
    lines.append(f"  average {s['average']:.6g}, worst {s['worst']:.6g} at {s['worst_point']}")
    if "worst_case_J_average" in s:
        lines.append(f"  worst-case J (R = {res.R:g}): average {s['worst_case_J_average']:.6g},"
                     f" lowest {s['worst_case_J_worst']:.6g}")
    return "\n".join(lines)



# ------------------------------------------------------------- a sweep directory's runs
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


__all__ = ["PERCENTILES", "band", "grid_record", "grid_table", "group_by_method",
           "json_number", "method_label", "percentile_band", "seed_band", "select",
           "sweep_record", "sweep_table", "write_band_csv", "write_band_json", "write_csv",
           "write_grid", "write_json"]
