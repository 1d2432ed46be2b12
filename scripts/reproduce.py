#!/usr/bin/env python
"""Reproduce the paper's figures: run each figure's sweep, collect it, plot it, tabulate it.

    python scripts/reproduce.py all                # every figure (scripts/reproduce_all)
    python scripts/reproduce.py fig1 fig4          # some figures
    python scripts/reproduce.py all --quick        # a smoke run: 2 seeds, a few iterations,
                                                   # env.reward=paper only (< 5 min)
    python scripts/reproduce.py all --plot-only    # re-collect and re-draw existing sweeps
    python scripts/reproduce.py --list
    python scripts/reproduce.py classic --jobs 2   # the deep envs' robustness study: the
                                                   # options of scripts/study_robustness.py

Each sweep is ``python train.py -m +experiment=<fig> hydra/launcher=joblib
hydra.launcher.n_jobs=<jobs> hydra.sweep.dir=<out>/<fig>/<variant> seed=... iterations=...``
(``--launcher submitit_local|slurm|ray`` run the same sweep through hydra-submitit-launcher
or hydra-ray-launcher instead: ``pip install -e ".[cluster]"`` or ``".[ray]"``; see
``launcher_overrides``). A failed job writes ``error.txt`` in its run dir and the
sweep goes on: the figure is drawn from the finished runs and the failures are listed.

Each figure's grid (panels R, curves, seeds, env) is read from its
``configs/experiment/<fig>.yaml``; its caption, plot and table are ``scripts/reproduction/``'s
(imported by path, next to this file); runs are ``robust_ac.run_dir``'s, seed bands
``robust_ac.report``'s.

Outputs under ``--out`` (default ``runs/reproduce``, ``runs/reproduce_quick`` with
``--quick``): the sweeps, ``figures/<fig>[_random].png``, ``results.md`` and ``results.json``.
``--docs`` (the default for a full ``all`` run) also copies the figures to ``docs/figures/``
and rewrites the generated block of ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from robust_ac.paper_eval import estimate_runs
from robust_ac.run_dir import failed_dirs, load_runs

ROOT = Path(__file__).resolve().parents[1]


def _script_module(name: str) -> ModuleType:
    """``scripts/<name>.py`` next to this file, imported by path."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parent /
                                                  f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _local_package(name: str) -> ModuleType:
    """The package ``scripts/<name>/`` next to this file, imported by path (no ``sys.path``
    edit: this folder is on it only when the script is run, not when it is imported)."""
    if name in sys.modules:
        return sys.modules[name]
    init = Path(__file__).resolve().parent / name / "__init__.py"
    spec = importlib.util.spec_from_file_location(name, init,
                                                  submodule_search_locations=[str(init.parent)])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its submodules and dataclasses look it up there
    spec.loader.exec_module(module)
    return module


reproduction = _local_package("reproduction")
FigureSpec = reproduction.FigureSpec
load_figures = reproduction.load_figures
final_rows, markdown_table = reproduction.final_rows, reproduction.markdown_table
paper_targets, plot_figure = reproduction.paper_targets, reproduction.plot_figure


@dataclass(frozen=True)
class Budget:
    seeds: int | None  # None: the experiment config's sweep (configs/experiment/<fig>.yaml)
    iterations: int | None  # None: the experiment config's


# The full budget is the experiment configs' own (seeds and iterations sized for a 2-core
# machine; docs/results.md states the wall-clock); --quick is a smoke run, by the figure's
# kind (FigureSpec.kind: exact PG or actor-critic, on a Garnet or on Taxi).
FULL = Budget(None, None)
QUICK = {"pg": Budget(2, 30), "taxi_pg": Budget(1, 10), "ac": Budget(2, 10),
         "taxi_ac": Budget(2, 4)}


def budget(spec: FigureSpec, quick: bool) -> Budget:
    """The budget of one figure's sweeps (``--quick``: a few seeds and iterations)."""
    return QUICK.get(spec.kind, Budget(1, 4)) if quick else FULL


def _variant_dir(out: Path, spec: FigureSpec, variant: str | None) -> Path:
    return out / spec.name / (variant or "default")


def _png_name(spec: FigureSpec, variant: str | None) -> str:
    return f"{spec.name}{'_' + variant if variant and variant != 'paper' else ''}.png"


LAUNCHERS = ("joblib", "basic", "submitit_local", "slurm", "ray")


def launcher_overrides(launcher: str, jobs: int) -> list[str]:
    """The Hydra overrides of ``--launcher``: joblib (``jobs`` processes), basic (one after
    the other), submitit_local (every job its own process at once), slurm
    (``configs/hydra/launcher/slurm.yaml``), ray (the cluster at ``RAY_ADDRESS`` with
    ``configs/hydra/launcher/ray_cluster.yaml``, else a local Ray instance of ``jobs`` CPUs)."""
    if launcher == "joblib":
        return ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    if launcher == "ray":
        if os.environ.get("RAY_ADDRESS"):
            return ["hydra/launcher=ray_cluster"]
        return ["hydra/launcher=ray", f"++hydra.launcher.ray.init.num_cpus={jobs}"]
    if launcher in ("submitit_local", "slurm"):
        return [f"hydra/launcher={launcher}"]
    return []


def sweep_command(spec: FigureSpec, variant: str | None, sweep_dir: Path, budget: Budget,
                  jobs: int, launcher: str) -> list[str]:
    """The ``train.py -m`` command line of one figure variant."""
    cmd = [sys.executable, str(ROOT / "train.py"), "-m", f"+experiment={spec.config_name}",
           f"hydra.sweep.dir={sweep_dir}"]
    if budget.seeds is not None:
        cmd.append(f"seed=range(0,{budget.seeds})")
    cmd += launcher_overrides(launcher, jobs)
    if budget.iterations is not None:
        cmd.append(f"iterations={budget.iterations}")
    if variant is not None:
        cmd.append(f"env.reward={variant}")
    return cmd + list(spec.overrides)


def run_sweep(spec: FigureSpec, variant: str | None, sweep_dir: Path, budget: Budget,
              jobs: int, launcher: str, log: Any) -> dict[str, Any]:
    """Run one sweep (replacing an old one in ``sweep_dir``); return its ``sweep.json``."""
    if sweep_dir.exists():
        shutil.rmtree(sweep_dir)
    sweep_dir.mkdir(parents=True)
    cmd = sweep_command(spec, variant, sweep_dir, budget, jobs, launcher)
    print(f"[{spec.name}/{variant or 'default'}] {' '.join(cmd[1:])}", file=log, flush=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    with (sweep_dir / "sweep.log").open("w") as f:
        rc = subprocess.call(cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, env=env)
    info = {"command": cmd[1:], "returncode": rc, "wall_s": time.perf_counter() - t0,
            "seeds": budget.seeds, "iterations": budget.iterations, "jobs": jobs,
            "launcher": launcher, "failed": [str(p) for p in failed_dirs(sweep_dir)]}
    (sweep_dir / "sweep.json").write_text(json.dumps(info, indent=2) + "\n")
    status = "ok" if rc == 0 else f"exit {rc}, {len(info['failed'])} failed job(s)"
    print(f"[{spec.name}/{variant or 'default'}] {info['wall_s']:.1f} s ({status})", file=log,
          flush=True)
    return info


def process(spec: FigureSpec, variant: str | None, sweep_dir: Path, out: Path,
            paper_samples: int, paper_repeats: int, jobs: int,
            plot_only: bool = False) -> dict[str, Any]:
    """Collect one sweep: the paper's bands, the figure, the table rows."""
    runs = load_runs(sweep_dir)
    t0 = time.perf_counter()
    targets = paper_targets(spec, runs) if paper_repeats > 0 else []
    paper = estimate_runs(targets, paper_samples, paper_repeats, n_jobs=jobs)
    paper_wall = time.perf_counter() - t0
    timing = sweep_dir / "paper_eval.json"  # the first (uncached) computation's wall-clock
    if plot_only and timing.exists():
        paper_wall = json.loads(timing.read_text())["wall_s"]
    elif not plot_only:
        timing.write_text(json.dumps({"wall_s": paper_wall}) + "\n")
    png = plot_figure(spec, runs, out / "figures" / _png_name(spec, variant), paper,
                      variant=variant, samples=paper_samples, repeats=paper_repeats)
    info_path = sweep_dir / "sweep.json"
    info = json.loads(info_path.read_text()) if info_path.exists() else {}
    return {"figure": spec.name, "variant": variant, "png": str(png),
            "rows": final_rows(spec, runs, paper), "sweep_wall_s": info.get("wall_s"),
            "paper_eval_wall_s": paper_wall, "failed": [str(p) for p in failed_dirs(sweep_dir)],
            "n_runs": len(runs),
            "seeds": len({r.get("seed") for r in runs}),
            "iterations": sorted({r.result["iterations"] for r in runs if r.finished})}


def render_markdown(results: list[dict[str, Any]], figures: dict[str, FigureSpec],
                    img_prefix: str, mode: str, total_wall: float | None, paper_samples: int,
                    paper_repeats: int) -> str:
    """The tables of every figure variant, with image links relative to ``img_prefix``."""
    lines = [f"Mode: **{mode}**. Paper's band: {paper_repeats} Alg. 5 estimates x "
             f"{paper_samples} samples around the seed-0 run.\n"]
    if total_wall is not None:
        lines.append(f"Total wall-clock of this reproduction (sweeps + Alg. 5 estimates + "
                     f"plots): **{total_wall / 60:.1f} min**.\n")
    sweeps = sum(r.get("sweep_wall_s") or 0.0 for r in results)
    paper = sum(r.get("paper_eval_wall_s") or 0.0 for r in results)
    lines.append(f"Sum over the figures below: sweeps {sweeps / 60:.1f} min, Alg. 5 estimates "
                 f"{paper / 60:.1f} min (wall-clock, {os.cpu_count()} cores).\n")
    for res in results:
        spec = figures[res["figure"]]
        variant = res["variant"]
        name = f"{spec.title}" + (f" — env.reward={variant}" if variant else "")
        lines.append(f"### {name}\n")
        lines.append(f"![{spec.name}]({img_prefix}{Path(res['png']).name})\n")
        wall = res["sweep_wall_s"]
        iters = "/".join(str(i) for i in res["iterations"]) or "?"
        lines.append(f"Sweep: {res['n_runs']} runs ({res['seeds']} seeds, "
                     f"{iters} iterations), wall-clock "
                     f"{'n/a' if wall is None else f'{wall:.0f} s'} on this machine; "
                     f"Alg. 5 estimates {res['paper_eval_wall_s']:.0f} s.\n")
        if res["failed"]:
            lines.append(f"**{len(res['failed'])} failed job(s)**: "
                         + ", ".join(Path(p).name for p in res["failed"]) + "\n")
        lines.append(markdown_table(res["rows"]))
        lines.append("")
    return "\n".join(lines)


BEGIN, END = "<!-- BEGIN GENERATED (scripts/reproduce.py) -->", "<!-- END GENERATED -->"


def update_docs(markdown: str, results: list[dict[str, Any]],
                docs_dir: Path = ROOT / "docs") -> Path:
    """Copy the figures to ``docs_dir/figures`` and replace the generated block of
    ``docs_dir/results.md`` (the text around it is kept)."""
    fig_dir = docs_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for res in results:
        if res.get("png"):
            shutil.copy2(res["png"], fig_dir / Path(res["png"]).name)
    doc = docs_dir / "results.md"
    text = doc.read_text() if doc.exists() else f"# Results\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text:
        text += f"\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1] if END in rest else ""
    doc.write_text(f"{head}{BEGIN}\n{markdown}\n{END}{tail}")
    return doc


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    if args_in[:1] == ["classic"]:  # the robustness study of the deep envs
        study = _script_module("study_robustness")
        return int(study.main(args_in[1:]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("figures", nargs="*", help="figure names (fig1 ... fig10) or 'all'")
    ap.add_argument("--quick", action="store_true", help="2 seeds and a few iterations")
    ap.add_argument("--out", type=Path, default=None, help="output root")
    ap.add_argument("--jobs", type=int, default=2, help="parallel jobs (both cores: 2)")
    ap.add_argument("--launcher", choices=LAUNCHERS, default="joblib",
                    help="joblib (default; --jobs processes), basic, submitit_local, slurm "
                    "(pip install -e '.[cluster]'; configs/hydra/launcher/slurm.yaml), ray "
                    "(pip install -e '.[ray]'; RAY_ADDRESS=<head> for a running cluster)")
    ap.add_argument("--plot-only", action="store_true", help="collect existing sweeps only")
    ap.add_argument("--variants", default=None,
                    help="comma list of env.reward variants for Garnet figures (paper,random)")
    ap.add_argument("--paper-samples", type=int, default=200, help="Alg. 5 samples (paper: 200)")
    ap.add_argument("--paper-repeats", type=int, default=30,
                    help="Alg. 5 estimates per policy (paper: 30; 0 skips the paper's band)")
    ap.add_argument("--docs", action=argparse.BooleanOptionalAction, default=None,
                    help="update docs/figures and docs/results.md (default: full 'all' runs)")
    ap.add_argument("--list", action="store_true", help="list the figures and exit")
    args = ap.parse_args(args_in)
    figures = load_figures()
    if args.list or not args.figures:
        for spec in figures.values():
            print(f"{spec.name:6s} {spec.title}  R={list(spec.panels)}  "
                  f"series={list(spec.series)}  seeds={len(spec.seeds)}  "
                  f"variants={[v or 'default' for v in spec.variants]}")
        return 0
    names = list(figures) if "all" in args.figures else args.figures
    unknown = [n for n in names if n not in figures]
    if unknown:
        ap.error(f"unknown figure(s) {unknown}; choose from {list(figures)} or all")
    mode = "quick" if args.quick else "full"
    out = (args.out or ROOT / "runs" / ("reproduce_quick" if args.quick else "reproduce"))
    out = out.resolve()
    docs = args.docs if args.docs is not None else ("all" in args.figures and not args.quick)
    if args.variants:
        wanted: set[str] | None = set(args.variants.split(","))
    else:  # --quick: the paper's reward only (each sweep costs ~10 s of start-up)
        wanted = {"paper"} if args.quick else None
    t0 = time.perf_counter()
    results = []
    for name in names:
        spec = figures[name]
        for variant in spec.variants:
            if wanted is not None and variant is not None and variant not in wanted:
                continue
            sweep_dir = _variant_dir(out, spec, variant)
            if not args.plot_only:
                run_sweep(spec, variant, sweep_dir, budget(spec, args.quick), args.jobs,
                          args.launcher, sys.stdout)
            if not sweep_dir.exists():
                print(f"[{name}] no sweep in {sweep_dir}", flush=True)
                continue
            results.append(process(spec, variant, sweep_dir, out, args.paper_samples,
                                   args.paper_repeats, args.jobs, args.plot_only))
    total = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(
        {"mode": mode, "total_wall_s": None if args.plot_only else total,
         "results": results}, indent=2, default=float) + "\n")
    md = render_markdown(results, figures, "figures/", mode,
                         None if args.plot_only else total, args.paper_samples,
                         args.paper_repeats)
    (out / "results.md").write_text(md + "\n")
    if docs:
        update_docs(md, results)
    failed = sum(len(r.get("failed", [])) for r in results)
    print(f"done in {total / 60:.1f} min: {out / 'results.md'}"
          + (f" ({failed} failed job(s))" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
