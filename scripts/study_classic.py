#!/usr/bin/env python
"""The classic-control study: CartPole-v1 and Acrobot-v1 with the defaults.

    python scripts/study_classic.py                  # the full study (about 1.5 h on 2 cores)
    python scripts/study_classic.py --jobs 2         # two processes (one torch thread each)
    python scripts/study_classic.py --seeds 5        # more seeds for the multi-seed groups
    python scripts/study_classic.py --quick          # a smoke run for CI, < 1 min

This is what produced the classic-control runs of ``docs/notes/probe_history.md``. It runs,
with the defaults only (the discrete family of ``configs/algo/robust_ac.yaml``, 500 iterations):

* CartPole-v1 (``env=cartpole``): robust_ac at R = 0.05 and ``algo=ac R=0.05``, seeds 0, 1, 2;
* Acrobot-v1 (``env=acrobot``): robust_ac at R = 0.0 and R = 0.1, seeds 0, 1;
* CartPole-v1, seed 0: robust_ac at R = 0.1 and R = 0.2 and the discount check
  ``algo=ac R=0.1 env.gamma=0.891`` and ``algo=ac R=0.2 env.gamma=0.792`` (γ(1-R)).

``--seeds N`` sets the number of seeds of the two multi-seed groups (CartPole R = 0.05 and
Acrobot); the discount check stays at seed 0. One run takes 2-10 min on one core (Acrobot
up to 20); the full study about 1.5 h on 2 cores with ``--jobs 2``.

Every run goes through ``robust_ac.trainer.train`` with a config composed by Hydra from the
repo's ``configs/`` (as ``train.py``; ``progress=false threads=1``) into
``<out>/runs/<key>/``; a run that has a ``summary.json`` is not trained again (its line says
"cached"), so an interrupted study continues where it stopped. For each run: the summary's
worst-case J (with its 95 % interval), port stochastic and greedy returns and training wall
clock, and the mean ± std return of 100 greedy episodes of **gymnasium's own env**
(``robust_ac.study.gym_eval``, seeds 10000-10099). For the CartPole groups,
the saved policies' return under perturbed physics (``robust_ac.evaluation.sweep.perturb_run``:
``length``, ``masspole``, ``force_mag`` over the grids of ``configs/perturb/``, 0.5x-2x in 16
values, 100 greedy episodes each on the batched port): the median over a group's runs at
0.5x, 1x, 2x and the minimum of that median over the grid. Both evaluations are cached in
the run dir (``study_gym.json``, ``study_perturb.json``).

Outputs: ``<out>/results.md`` (the runs table and the perturbation table) and
``<out>/results.json``; results.md is printed at the end.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac import study
from robust_ac.run_dir import load_config
from robust_ac.study import GYM_SEED, Budget, fmt, markdown_table

ROOT = Path(__file__).resolve().parents[1]
NOMINAL_GAMMA = 0.99
PARAMS = ("length", "masspole", "force_mag")
FACTORS = (0.5, 1.0, 2.0)  # the perturbation table's columns
ENV_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}


# ---------------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class Job:
    """One training run and where its results go."""

    env: str  # the env config group: cartpole | acrobot
    algo: str
    R: float
    seed: int
    gamma: float | None = None  # an env.gamma override (the discount check)
    group: str | None = None  # the perturbation table's row (CartPole only)

    @property
    def key(self) -> str:
        g = f"_g{self.gamma:g}" if self.gamma is not None else ""
        return f"{self.env}/{self.algo}_R{self.R:g}{g}_s{self.seed}"

    def overrides(self, quick: bool) -> list[str]:
        return study.train_overrides(self.env, self.algo, self.R, self.seed, self.gamma,
                                     quick=quick)


FULL = Budget(False, 100, 100, None)
QUICK = Budget(True, 2, 2, 3)


def group_label(algo: str, R: float, gamma: float | None) -> str:
    if gamma is not None and not math.isclose(gamma, NOMINAL_GAMMA):
        return f"{algo} at γ = {gamma:g}"
    return f"{algo} R = {R:g}" if algo == "robust_ac" else algo


def study_jobs(seeds: int | None, quick: bool) -> list[Job]:
    """The runs of the study, in the order of the docs' table."""
    if quick:
        return [Job("cartpole", "robust_ac", 0.05, 0, group="robust_ac R = 0.05"),
                Job("cartpole", "ac", 0.05, 0, group="ac")]
    cart = range(3 if seeds is None else seeds)
    acro = range(2 if seeds is None else seeds)
    jobs = [Job("cartpole", "robust_ac", 0.05, s, group="robust_ac R = 0.05") for s in cart]
    jobs += [Job("cartpole", "ac", 0.05, s, group="ac") for s in cart]
    jobs += [Job("acrobot", "robust_ac", R, s) for R in (0.0, 0.1) for s in acro]
    for R, g in ((0.1, 0.891), (0.2, 0.792)):
        jobs.append(Job("cartpole", "robust_ac", R, 0, group=group_label("robust_ac", R, None)))
        jobs.append(Job("cartpole", "ac", R, 0, gamma=g, group=group_label("ac", R, g)))
    return jobs


# ------------------------------------------------------------------------------ one run
def train_job(job: Job, out: Path, quick: bool) -> tuple[dict[str, Any], bool]:
    """Train ``job`` (or read its finished ``summary.json``): the summary, whether cached."""
    return study.train_run(out / "runs" / job.key, job.overrides(quick))


def grid_factors(param: str, n: int | None) -> list[float]:
    """The factors of ``configs/perturb/cartpole_<param>.yaml``; ``n`` (the quick mode): the
    first ``n`` of 0.5, 1, 2 instead (``n`` evenly spaced from 0.5 to 2 when more)."""
    return study.grid_factors(f"cartpole_{param}", n, FACTORS)


def perturb_eval(run_dir: Path, budget: Budget) -> dict[str, Any]:
    """Per parameter: the factors and the mean return at each (cached)."""
    factors = {p: grid_factors(p, budget.perturb_values) for p in PARAMS}
    return study.perturb_eval(run_dir, factors, budget.perturb_episodes)


def process(job: Job, out: Path, budget: Budget) -> dict[str, Any]:
    """Train (or read) one run and evaluate it: its record for the tables."""
    import torch

    torch.set_num_threads(1)
    summary, cached = train_job(job, out, budget.quick)
    run_dir = out / "runs" / job.key
    gym = study.gym_eval(run_dir, budget.gym_episodes)
    rec: dict[str, Any] = {
        "key": job.key, "env": summary.get("env", ENV_IDS[job.env]), "algo": job.algo,
        "R": job.R, "seed": job.seed, "gamma": float(load_config(run_dir).gamma),
        "group": job.group, "cached": cached,
        **{k: summary.get(k) for k in ("worst_case_J", "worst_case_J_ci", "nominal_return_mean",
                                       "greedy_return_mean", "wall_s", "iterations")},
        "gym_mean": gym["mean"], "gym_std": gym["std"], "gym_episodes": len(gym["returns"]),
    }
    if job.group is not None:
        pert = perturb_eval(run_dir, budget)
        rec["perturb"] = {p: pert[p] for p in PARAMS}
    return rec


def run_all(jobs: Sequence[Job], out: Path, budget: Budget,
            n_jobs: int) -> dict[str, dict[str, Any]]:
    """Every job's record by key, ``n_jobs`` processes at a time (1: in this process)."""
    finished = 0
    t0 = time.perf_counter()

    def done(job: Job, rec: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        state = "cached" if rec["cached"] else "trained"
        print(f"[{finished}/{len(jobs)} {time.perf_counter() - t0:6.0f}s] {rec['key']} "
              f"({state}, wall {rec['wall_s']:.0f}s): gymnasium {rec['gym_mean']:.1f} ± "
              f"{rec['gym_std']:.1f}", flush=True)

    recs = study.run_jobs(process, jobs, out, budget, n_jobs=n_jobs, done=done)
    return {rec["key"]: rec for rec in recs}


# -------------------------------------------------------------------------------- tables

def runs_table(recs: Sequence[dict[str, Any]]) -> str:
    rows = []
    for r in recs:
        algo = r["algo"]
        if not math.isclose(r["gamma"], NOMINAL_GAMMA):
            algo += f" (γ = {r['gamma']:g})"
        ci = r["worst_case_J_ci"] or [math.nan, math.nan]
        rows.append([r["env"], algo, f"{r['R']:g}", str(r["seed"]), fmt(r["wall_s"], ".0f"),
                     f"{fmt(r['worst_case_J'], '.3f')} [{fmt(ci[0], '.3f')}, {fmt(ci[1], '.3f')}]",
                     fmt(r["nominal_return_mean"], ".1f"), fmt(r["greedy_return_mean"], ".1f"),
                     f"{fmt(r['gym_mean'], '.1f')} ± {fmt(r['gym_std'], '.1f')}"])
    head = ["env", "algo", "R", "seed", "training wall (s)",
            "worst-case J at R (at the run's γ), MC [95% CI]", "port: stochastic return",
            "port: greedy return", "gymnasium's own env, greedy"]
    return markdown_table(head, rows)


def perturb_groups(recs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per CartPole group: the median over its runs of the mean return at each factor."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in recs:
        if r.get("group") is not None:
            groups.setdefault(r["group"], []).append(r)
    out = []
    for name, runs in groups.items():
        entry: dict[str, Any] = {"group": name, "runs": [r["key"] for r in runs],
                                 "seeds": [r["seed"] for r in runs]}
        for p in PARAMS:
            x = np.asarray(runs[0]["perturb"][p]["factors"])
            med = np.median(np.asarray([r["perturb"][p]["mean"] for r in runs]), axis=0)
            at = {f"{f:g}": study.value_at(x, med, f) for f in FACTORS}
            entry[p] = {"factors": x.tolist(), "median": med.tolist(), "at": at,
                        "min": float(med.min()), "argmin_factor": float(x[int(med.argmin())])}
        out.append(entry)
    return out


def perturb_table(groups: Sequence[dict[str, Any]]) -> str:
    rows = []
    for g in groups:
        n = len(g["runs"])
        label = (f"{g['group']}, {n} seeds (median)" if n > 1
                 else f"{g['group']}, seed {g['seeds'][0]}")
        cells = []
        for p in PARAMS:
            at = g[p]["at"]
            cells.append(" / ".join(fmt(at[f"{f:g}"], ".0f") for f in FACTORS)
                         + f" (min {g[p]['min']:.1f})")
        rows.append([label, *cells])
    head = ["runs", *(f"{p} 0.5x / 1x / 2x (min over the grid)" for p in PARAMS)]
    return markdown_table(head, rows)


def markdown(recs: Sequence[dict[str, Any]], groups: Sequence[dict[str, Any]],
             budget: Budget) -> str:
    n_grid = budget.perturb_values or len(grid_factors(PARAMS[0], None))
    train_s = sum(float(r["wall_s"] or 0.0) for r in recs)
    return "\n".join([
        "## Classic control: CartPole-v1 and Acrobot-v1 (scripts/study_classic.py)", "",
        f"Mode: **{'quick (a smoke run: not results)' if budget.quick else 'full'}**; "
        f"{len(recs)} runs, {train_s / 60:.1f} min of training loops in all (the sum of the "
        "runs' `wall_s`). Worst-case J: the Monte-Carlo estimate at the run's R (95% "
        "interval); \"port\" columns: the trainer's own evaluation on the batched port; "
        f"gymnasium: mean ± std of {budget.gym_episodes} greedy episodes of gymnasium's own "
        f"env (seeds {GYM_SEED}-{GYM_SEED + budget.gym_episodes - 1}).", "",
        runs_table(recs), "",
        f"**Return under perturbed physics** (CartPole; {n_grid} factors from 0.5x to 2x the "
        f"trained value, {budget.perturb_episodes} greedy episodes each on the batched port; "
        "median over the group's runs of each run's mean return; in brackets the minimum of "
        "that median over the grid):", "",
        perturb_table(groups), ""])


# ---------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a smoke run (< 1 min)")
    ap.add_argument("--seeds", type=int, default=None,
                    help="seeds of the multi-seed groups (default 3 CartPole, 2 Acrobot)")
    ap.add_argument("--jobs", type=int, default=1, help="processes (one torch thread each)")
    ap.add_argument("--out", type=Path, default=Path("study_classic"))
    args = ap.parse_args(argv)
    if args.seeds is not None and args.seeds < 1:
        ap.error("--seeds must be >= 1")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    budget = QUICK if args.quick else FULL
    t0 = time.perf_counter()
    recs = list(run_all(study_jobs(args.seeds, args.quick), out, budget, args.jobs).values())
    groups = perturb_groups(recs)
    text = markdown(recs, groups, budget)
    (out / "results.md").write_text(text)
    (out / "results.json").write_text(json.dumps(
        {"quick": budget.quick, "runs": recs, "perturbation": groups,
         "gym_median_by_group": _gym_medians(recs)}, indent=1) + "\n")
    print(text)
    print(f"wall-clock of this call: {(time.perf_counter() - t0) / 60:.1f} min")
    return 0


def _gym_medians(recs: Sequence[dict[str, Any]]) -> dict[str, float]:
    """The median gymnasium return over seeds of each (env, algo, R, γ)."""
    by: dict[str, list[float]] = {}
    for r in recs:
        by.setdefault(f"{r['env']} {group_label(r['algo'], r['R'], r['gamma'])}", []).append(
            r["gym_mean"])
    return {k: statistics.median(v) for k, v in by.items()}


if __name__ == "__main__":
    raise SystemExit(main())
