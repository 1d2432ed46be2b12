#!/usr/bin/env python
"""The tabular study: do the defaults reach J*, and where does robustness matter?

    python scripts/study_tabular.py                      # both parts (one core: see --help)
    python scripts/study_tabular.py --part targets       # (a) the targets table only
    python scripts/study_tabular.py --part robustness    # (b) where robustness matters
    python scripts/study_tabular.py --quick              # a smoke run, < 1 min
    python scripts/study_tabular.py --jobs 2 --docs      # two processes; write docs/results.md
    python scripts/study_tabular.py --part targets --envs "CliffWalking,Taxi" --ac-iterations 1000
                                   # some target envs at another robust_ac budget (own --out)

(a) **Targets**: rpg and robust_ac with their default configs (``configs/algo/``; nothing is
tuned here), relative gap ``(J* - J) / |J*|`` of the exact worst-case J, median of 5 seeds
(Garnets: 5 instances, ``env.seed = seed``) on FrozenLake 4x4 and 8x8, CliffWalking, Taxi and
random-reward Garnets G(12,6), G(30,20) without and with termination
(``env.terminal_prob=0.2``), R in {0.1, 0.2}.

(b) **Where robustness matters**: a suite of terminating MDPs (docs/method.md §2: without
termination the robust optimum is the nominal one at discount γ(1-R)). For each instance and
R: the ``diagnose`` figures (J*_R, the nominal optimum's worst-case J, the price of
non-robustness), then rpg vs pg and robust_ac vs ac (defaults), scored by the exact
worst-case J at R. Instances that are not Garnet configs are written as ``.npz`` models and
trained through ``env=npz env.path=...``.

Every run goes through ``robust_ac.trainer.train`` with a composed config (as ``train.py``),
one torch thread each, into ``<out>/runs/<key>/``; a run with a ``summary.json`` is not run
again, so an interrupted study continues where it stopped (``<out>/provenance.txt`` keeps
the commit and the defaults of the first call). Outputs: ``<out>/results.md`` and
``<out>/results.json``; ``--docs`` also rewrites the study's generated block at the end of
``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from robust_ac import study  # noqa: E402
from robust_ac.mdp import TabularMDP  # noqa: E402
from robust_ac.study import markdown_table  # noqa: E402
from robust_ac.study import median_or_nan as _median  # noqa: E402

R_VALUES = (0.1, 0.2)
SEEDS = tuple(range(5))
TERMINAL_PROB = 0.2  # the targets' "with termination" Garnets
RPG_TARGET, AC_TARGET = 1e-3, 0.02  # the targets: relative gap of rpg and of robust_ac
BEGIN = "<!-- BEGIN GENERATED (scripts/study_tabular.py) -->"
END = "<!-- END GENERATED (scripts/study_tabular.py) -->"


# ---------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Job:
    """One training run: its directory name under ``<out>/runs`` and its overrides."""

    key: str
    overrides: tuple[str, ...]


def run_job(job: Job, out: Path) -> dict[str, Any]:
    """Train ``job`` (or read its finished ``summary.json``); returns the summary."""
    run_dir = out / "runs" / job.key
    summary, cached = study.train_run(run_dir, [*job.overrides, "progress=false", "threads=1"])
    return _with_greedy(summary, run_dir) if cached else summary


def _with_greedy(summary: dict[str, Any], run_dir: Path) -> dict[str, Any]:
    """``summary`` with the arg-max policy's ``greedy_relative_gap``, computed from the
    run's ``policy.npy`` and ``mdp.npz`` where a run made before that key lacks it."""
    if "greedy_relative_gap" in summary or not (run_dir / "policy.npy").exists():
        return summary
    import torch

    from robust_ac.evaluation.exact import greedy_policy, relative_gap
    from robust_ac.mdp import robust_objective
    from robust_ac.run_dir import load_mdp

    policy = torch.as_tensor(np.load(run_dir / "policy.npy"), dtype=torch.float64)
    J = float(robust_objective(load_mdp(run_dir), greedy_policy(policy), summary["R"]))
    return {**summary, "greedy_worst_case_J": J,
            "greedy_relative_gap": relative_gap(summary["J_star"], J)}


def run_all(jobs: Sequence[Job], out: Path, n_jobs: int) -> dict[str, dict[str, Any]]:
    """Every job's summary by key, ``n_jobs`` processes at a time (1: in this process)."""
    finished = 0
    t0 = time.perf_counter()

    def done(job: Job, summary: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        print(f"[{finished}/{len(jobs)} {time.perf_counter() - t0:6.0f}s] {job.key}: "
              f"relative gap {summary['relative_gap']:.3g} ({summary['wall_s']:.1f}s)",
              flush=True)

    summaries = study.run_jobs(run_job, jobs, out, n_jobs=n_jobs, done=done)
    return {job.key: summary for job, summary in zip(jobs, summaries, strict=True)}


# ------------------------------------------------------------------------------ settings
@dataclass(frozen=True)
class Budget:
    """Iterations per algorithm (``None``: the algorithm's default) and the grid."""

    seeds: tuple[int, ...] = SEEDS
    R: tuple[float, ...] = R_VALUES
    iterations: dict[str, int | None] = field(default_factory=dict)
    ac_seeds: tuple[int, ...] = (0, 1, 2)  # training seeds on a fixed (non-random) MDP
    ac_overrides: tuple[str, ...] = ()  # Hydra overrides of the robust_ac/ac runs (probes)

    def overrides(self, algo: str) -> list[str]:
        """The budget's overrides of one ``algo``'s runs."""
        n = self.iterations.get(algo)
        extra = list(self.ac_overrides) if algo in ("robust_ac", "ac") else []
        return ([] if n is None else [f"iterations={n}"]) + extra


FULL = Budget()
QUICK = Budget(seeds=(0,), R=(0.2,), ac_seeds=(0,),
               iterations={"rpg": 30, "pg": 30, "robust_ac": 3, "ac": 3})


@dataclass(frozen=True)
class TargetEnv:
    label: str
    overrides: tuple[str, ...]
    garnet: bool  # seeds pick the instance (env.seed = seed)


TARGET_ENVS = (
    TargetEnv("FrozenLake 4x4", ("env=frozenlake",), False),
    TargetEnv("FrozenLake 8x8", ("env=frozenlake", "+env.kwargs.map_name=8x8"), False),
    TargetEnv("CliffWalking", ("env=cliffwalking",), False),
    TargetEnv("Taxi", ("env=taxi",), False),
    TargetEnv("G(12,6), random r", ("env=garnet", "env.reward=random"), True),
    TargetEnv("G(30,20), random r", ("env=garnet", "env.reward=random", "env.n_states=30",
                                     "env.n_actions=20"), True),
    TargetEnv(f"G(12,6), random r, terminal_prob {TERMINAL_PROB}",
              ("env=garnet", "env.reward=random", f"env.terminal_prob={TERMINAL_PROB}"), True),
    TargetEnv(f"G(30,20), random r, terminal_prob {TERMINAL_PROB}",
              ("env=garnet", "env.reward=random", "env.n_states=30", "env.n_actions=20",
               f"env.terminal_prob={TERMINAL_PROB}"), True),
)
QUICK_TARGETS = (TARGET_ENVS[0], TARGET_ENVS[6])


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")


def target_jobs(envs: Sequence[TargetEnv], budget: Budget) -> list[Job]:
    jobs = []
    for env in envs:
        for R in budget.R:
            for seed in budget.seeds:
                inst = [f"env.seed={seed}"] if env.garnet else []
                for algo in ("rpg", "robust_ac"):
                    jobs.append(Job(f"targets/{_slug(env.label)}/R{R}/{algo}_s{seed}",
                                    (*env.overrides, *inst, f"algo={algo}", f"R={R}",
                                     f"seed={seed}", *budget.overrides(algo))))
    return jobs


# --------------------------------------------------------------------------------- suite
def signed_garnet(seed: int, n: int = 10, A: int = 3, terminal_prob: float = 0.3,
                  low: float = -1.0) -> TabularMDP:
    """``garnet(n, A, reward="random", terminal_prob=...)`` with its rewards mapped from
    [0, 1) to [low, 1): the same kernel and terminal pairs, rewards of both signs."""
    from robust_ac.envs import garnet

    g = garnet(n, A, reward="random", seed=seed, terminal_prob=terminal_prob, gamma=0.9)
    return TabularMDP(g.P, low + (1.0 - low) * g.r, g.gamma, g.rho)


def machine_replacement(wear_levels: int = 8, wear: float = 0.5, repair: float = -0.5,
                        salvage: float = 0.5, gamma: float = 0.9) -> TabularMDP:
    """Machine replacement (after Delage & Mannor 2010) with a scrap action and a wreck.

    States 0..W-1 are wear levels (0 = new) and W a wreck. In wear level s: ``operate``
    earns ``1 - s/(W-1)`` and wears one level with probability ``wear``; ``repair`` costs
    ``repair`` and makes it new; ``scrap`` earns ``salvage · (1 - s/(W-1))`` and ends the
    episode. The wreck costs 1 per step whatever the action and is never reached under the
    nominal kernel: only nature (R-contamination) sends the machine there. Starts new.
    """
    W = wear_levels
    P = np.zeros((W + 1, 3, W + 1))
    r = np.zeros((W + 1, 3))
    for s in range(W):
        output = 1.0 - s / (W - 1)
        r[s] = (output, repair, salvage * output)
        P[s, 0, min(s + 1, W - 1)] += wear
        P[s, 0, s] += 1.0 - wear
        P[s, 1, 0] = 1.0  # scrap (action 2) terminates: its row stays zero
    r[W] = -1.0
    P[W, :, W] = 1.0
    rho = np.zeros(W + 1)
    rho[0] = 1.0
    return TabularMDP(P, r, gamma, rho)


@dataclass(frozen=True)
class Family:
    """Instances of the suite: Garnet overrides, or models written to ``.npz``."""

    label: str
    note: str
    make: Callable[[int], TabularMDP] | None  # seed -> model (None: a Garnet config)
    overrides: tuple[str, ...] = ()  # with make=None: env=garnet overrides (+ env.seed)
    random: bool = True  # seeds pick instances; else one model, seeds train
    learners: tuple[str, ...] = ("rpg", "pg", "robust_ac", "ac")


SUITE = (
    Family("T-Garnet G(10,3), r in [-1,1), terminal_prob 0.3",
           "each (s, a) terminal w.p. 0.3; rewards of both signs", signed_garnet),
    Family("Machine replacement with scrap and wreck",
           "9 states, 3 actions; only nature reaches the wreck", lambda _s: machine_replacement(),
           random=False),
    Family("Control: G(10,3), r in [-1,1), no termination", "the same rewards, no terminal pairs",
           lambda s: signed_garnet(s, terminal_prob=0.0), learners=("rpg", "pg")),
    Family("Control: T-Garnet G(10,3), r in [0,1), terminal_prob 0.3",
           "env=garnet env.reward=random: rewards >= 0, so nature's worst is termination",
           None, ("env=garnet", "env.n_states=10", "env.n_actions=3", "env.reward=random",
                  "env.terminal_prob=0.3"), learners=("rpg", "pg")),
)
QUICK_SUITE = SUITE[:2]


def _instances(family: Family, budget: Budget) -> list[int]:
    return list(budget.seeds) if family.random else [0]


def suite_env(family: Family, instance: int, out: Path) -> tuple[str, ...]:
    """The env overrides of one instance (writes its ``.npz`` where it is no Garnet config)."""
    if family.make is None:
        return (*family.overrides, f"env.seed={instance}")
    path = out / "models" / f"{_slug(family.label)}_i{instance}.npz"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **family.make(instance).to_numpy())
    return ("env=npz", f"env.path={path}")


def suite_jobs(suite: Sequence[Family], budget: Budget, out: Path) -> list[Job]:
    jobs = []
    for family in suite:
        for inst in _instances(family, budget):
            env = suite_env(family, inst, out)
            for R in budget.R:
                for algo in family.learners:
                    exact = algo in ("rpg", "pg")  # deterministic given the model
                    seeds = [inst] if family.random or exact else list(budget.ac_seeds)
                    for seed in seeds:
                        jobs.append(Job(f"suite/{_slug(family.label)}/i{inst}/R{R}/{algo}_s{seed}",
                                        (*env, f"algo={algo}", f"R={R}", f"seed={seed}",
                                         *budget.overrides(algo))))
    return jobs


def suite_diagnoses(suite: Sequence[Family], budget: Budget,
                    out: Path) -> dict[tuple[str, int, float], Any]:
    """``diagnose`` of every instance at every R, on the model the runs train on."""
    from robust_ac.build import build, validate
    from robust_ac.evaluation.diagnosis import diagnose

    found = {}
    for family in suite:
        for inst in _instances(family, budget):
            cfg = study.compose_config([*suite_env(family, inst, out), "algo=rpg"])
            mdp = build(validate(cfg)).mdp
            assert mdp is not None
            for R in budget.R:
                found[(family.label, inst, R)] = diagnose(mdp, R)
    return found


# -------------------------------------------------------------------------------- tables
def _gap(x: float) -> str:
    if math.isnan(x):
        return "n/a"
    return "0" if x == 0 else ("< 1e-12" if abs(x) < 1e-12 else f"{x:.2e}")


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100 * x:.2f}%"


def targets_table(envs: Sequence[TargetEnv], budget: Budget,
                  res: dict[str, dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    rows, data = [], []
    for env in envs:
        for R in budget.R:
            def runs(algo: str, env: TargetEnv = env, R: float = R) -> list[dict[str, Any]]:
                return [res[f"targets/{_slug(env.label)}/R{R}/{algo}_s{s}"] for s in budget.seeds]

            rpg, ac = runs("rpg"), runs("robust_ac")
            g_rpg = [r["relative_gap"] for r in rpg]
            g_ac = [r["relative_gap"] for r in ac]
            g_greedy = [r["greedy_relative_gap"] for r in ac]
            m_rpg, m_ac, m_greedy = _median(g_rpg), _median(g_ac), _median(g_greedy)
            data.append({"env": env.label, "R": R, "rpg_gaps": g_rpg, "robust_ac_gaps": g_ac,
                         "robust_ac_greedy_gaps": g_greedy,
                         "J_star": _median([r["J_star"] for r in rpg]),
                         "robust_ac_score": [r["normalized_score"] for r in ac],
                         "wall_s": {"rpg": [r["wall_s"] for r in rpg],
                                    "robust_ac": [r["wall_s"] for r in ac]}})
            rows.append([env.label, f"{R:g}", f"{_median([r['J_star'] for r in rpg]):.4g}",
                         f"{_gap(m_rpg)} (max {_gap(max(g_rpg))})",
                         "yes" if m_rpg <= RPG_TARGET else "**no**",
                         f"{_pct(m_ac)} [{_pct(min(g_ac))}, {_pct(max(g_ac))}]",
                         "yes" if m_ac <= AC_TARGET
                         else f"**no**: misses by {_pct(m_ac - AC_TARGET)}",
                         f"{_pct(m_greedy)} [{_pct(min(g_greedy))}, {_pct(max(g_greedy))}]"
                         + ("" if m_greedy <= AC_TARGET else " (**> 2%**)"),
                         f"{_median([r['normalized_score'] for r in ac]):.3f}",
                         f"{_median([r['wall_s'] for r in rpg]):.1f} / "
                         f"{_median([r['wall_s'] for r in ac]):.1f}"])
    head = ["env", "R", "J* (median)", "rpg relative gap: median (max)", "rpg ≤ 1e-3",
            "robust_ac relative gap: median [min, max]", "robust_ac ≤ 2%",
            "robust_ac's arg-max policy: median [min, max]",
            "robust_ac normalized score (median)", "s/run rpg / robust_ac"]
    return markdown_table(head, rows, rule="---|"), data


def _runs(res: dict[str, dict[str, Any]], family: Family, inst: int, R: float,
          algo: str, budget: Budget) -> list[dict[str, Any]]:
    exact = algo in ("rpg", "pg")
    seeds = [inst] if family.random or exact else list(budget.ac_seeds)
    return [res[f"suite/{_slug(family.label)}/i{inst}/R{R}/{algo}_s{s}"] for s in seeds]


def suite_tables(suite: Sequence[Family], budget: Budget, res: dict[str, dict[str, Any]],
                 diag: dict[tuple[str, int, float], Any]) -> tuple[str, list[dict[str, Any]]]:
    """Per family and R: the diagnose figures and the learners' worst-case J (medians over
    instances, or over training seeds on a single model), then a per-instance table."""
    summary_rows, detail_rows, data = [], [], []
    for family in suite:
        for R in budget.R:
            insts = _instances(family, budget)
            ds = [diag[(family.label, i, R)] for i in insts]
            matters = sum(d.relative_price >= 0.01 for d in ds)
            J = {a: [_median([r["worst_case_J"] for r in _runs(res, family, i, R, a, budget)])
                     for i in insts] for a in family.learners}
            gap = {a: [_median([r["relative_gap"] for r in _runs(res, family, i, R, a, budget)])
                       for i in insts] for a in family.learners}
            ac = "robust_ac" in family.learners
            wins = (sum(x > y + 1e-6 * (1 + abs(d.J_robust))
                        for x, y, d in zip(J["robust_ac"], J["ac"], ds, strict=True))
                    if ac else None)
            summary_rows.append([
                family.label, f"{R:g}", str(len(insts)),
                f"{sum(d.strictly_worse_states > 0 for d in ds)}/{len(ds)}",
                f"{matters}/{len(ds)}",
                f"{_median([d.J_robust for d in ds]):.4g}",
                f"{_median([d.J_nominal_policy_at_R for d in ds]):.4g}",
                f"{_median([d.price for d in ds]):.4g} "
                f"({_pct(_median([d.relative_price for d in ds]))})",
                *(f"{_median(J[a]):.4g} ({_pct(_median(gap[a]))})" if a in J else "—"
                  for a in ("rpg", "pg", "robust_ac", "ac")),
                "—" if wins is None else f"{wins}/{len(insts)}"])
            for i, d in zip(insts, ds, strict=True):
                runs = {a: _runs(res, family, i, R, a, budget) for a in family.learners}
                detail_rows.append([
                    family.label, str(i) if family.random else "—", f"{R:g}",
                    f"{d.J_robust:.4g}", f"{d.J_nominal_policy_at_R:.4g}",
                    f"{d.price:.4g} ({_pct(d.relative_price)})",
                    f"{d.differ_states} ({d.strictly_worse_states})",
                    *(_cell([r["worst_case_J"] for r in runs[a]]) if a in runs else "—"
                      for a in ("rpg", "pg", "robust_ac", "ac"))])
                data.append({"family": family.label, "instance": i, "R": R,
                             "J_star_R": d.J_robust, "J_nominal_at_R": d.J_nominal_policy_at_R,
                             "price": d.price, "relative_price": d.relative_price,
                             "differ": d.differ_states, "strictly_worse": d.strictly_worse_states,
                             **{a: [r["worst_case_J"] for r in runs[a]] for a in runs}})
    head = ["family", "R", "instances", "optima differ (strictly)", "price ≥ 1%",
            "J*_R", "nominal optimum's worst-case J", "price of non-robustness (%)",
            "rpg: worst-case J (gap)", "pg", "robust_ac", "ac", "robust_ac > ac"]
    detail_head = ["family", "instance", "R", "J*_R", "nominal optimum at R", "price",
                   "states differ (strictly)", "rpg", "pg", "robust_ac", "ac"]
    return (markdown_table(head, summary_rows, rule="---|")
            + "\n\nPer instance (exact worst-case J at R; robust_ac/ac on the machine: "
            "median [min, max] over training seeds):\n\n"
            + markdown_table(detail_head, detail_rows, rule="---|")), data


def _cell(xs: Sequence[float]) -> str:
    if len(xs) == 1:
        return f"{xs[0]:.4g}"
    return f"{_median(xs):.4g} [{min(xs):.4g}, {max(xs):.4g}]"


# ---------------------------------------------------------------------------- provenance
def provenance() -> str:
    """The commit, whether the code and configs differ from it, and robust_ac's defaults."""
    from omegaconf import OmegaConf

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                                  timeout=30).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    dirty = git("status", "--porcelain", "--", "src", "configs")
    algos = {a: study.compose_config([f"algo={a}"]) for a in ("rpg", "robust_ac")}
    parts = []
    for a, cfg in algos.items():
        node = OmegaConf.to_container(cfg.algo, resolve=False)
        values = OmegaConf.to_container(cfg.algo, resolve=True)
        assert isinstance(node, dict) and isinstance(values, dict)
        # the env family's values (env=garnet; the toy-text and npz files state the same)
        node = {k: values[k] if str(v).startswith("${env.") else v for k, v in node.items()}
        keys = ", ".join(f"{k}={v}" for k, v in node.items() if k not in ("name",))
        parts.append(f"`{a}` (model {cfg.model.policy}/{cfg.model.critic}): {keys}")
    return (f"Commit {git('rev-parse', '--short', 'HEAD') or '?'}"
            f"{' with uncommitted changes in src/ or configs/' if dirty else ''}; "
            f"defaults used (the tabular env family's values): " + "; ".join(parts) + ".")


# ---------------------------------------------------------------------------------- main
def markdown(parts: dict[str, str], quick: bool, train_s: float, n_runs: int) -> str:
    lines = [f"Mode: **{'quick (a smoke run: not results)' if quick else 'full'}**; "
             f"{n_runs} runs, {train_s / 60:.1f} min of training loops in all (the sum of "
             "the runs' `wall_s`, one torch thread each; building the models, J* and the "
             "evaluations come on top).", "", parts["provenance"], ""]
    if "targets" in parts:
        lines += ["### Targets: relative gap to J* with the default configs", "",
                  "Relative gap `(J* - J) / |J*|` of the exact worst-case J at R (the study's "
                  "targets: rpg ≤ 1e-3, robust_ac ≤ 2%). Median over 5 seeds; on the Garnets "
                  "the seed is also the instance (`env.seed = seed`), on the toy-text envs "
                  "it is the training seed (rpg is deterministic there: its 5 runs agree).",
                  "", parts["targets"], ""]
    if "suite" in parts:
        lines += ["### Where robustness matters: terminating MDPs", "",
                  "`diagnose` figures and the learners' exact worst-case J at R (medians over "
                  "instances; in brackets the gap `(J*_R - J) / |J*_R|`; percentages are of "
                  "`|J*_R|`). \"Optima differ (strictly)\": instances where the "
                  "nominal-optimal action is strictly worse at R in some state; \"price ≥ "
                  "1%\": instances where the nominal optimum loses at least 1% of `|J*_R|` "
                  "under the worst case. \"robust_ac > ac\": instances where robust AC ends "
                  "with the higher worst-case J.", "", parts["suite"], ""]
    return "\n".join(lines)


def update_docs(text: str, doc: Path = ROOT / "docs" / "results.md") -> Path:
    """Replace the study's generated block at the end of ``doc`` (appended if absent)."""
    current = doc.read_text() if doc.exists() else "# Results\n"
    block = f"{BEGIN}\n{text}\n{END}\n"
    if BEGIN in current and END in current:
        head, rest = current.split(BEGIN, 1)
        after = rest.split(END, 1)[1].lstrip("\n")
        current = head + block + (f"\n{after}" if after else "")
    else:
        current = current.rstrip("\n") + "\n\n" + block
    doc.write_text(current)
    return doc


def select_envs(spec: str, envs: Sequence[TargetEnv]) -> tuple[TargetEnv, ...]:
    """The target envs ``--envs spec`` keeps: items separated by ``;`` (by ``,`` when there
    is no ``;`` and ``spec`` is not itself a label, since labels hold commas); an item equal
    to a label keeps exactly that label, any other item the labels that contain it."""
    labels = {e.label for e in envs}
    sep = ";" if ";" in spec or spec.strip() in labels else ","
    items = [k.strip() for k in spec.split(sep) if k.strip()]
    return tuple(e for e in envs
                 if any(e.label == k if k in labels else k in e.label for k in items))


def parse_args(argv: list[str] | None) -> tuple[argparse.Namespace, Path, Budget,
                                                tuple[TargetEnv, ...]]:
    """The command line, checked: ``(args, out dir, budget, target envs)``; exit 2 on bad
    input."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=("all", "targets", "robustness"), default="all")
    ap.add_argument("--quick", action="store_true", help="a smoke run (< 1 min)")
    ap.add_argument("--jobs", type=int, default=1, help="processes (one torch thread each)")
    ap.add_argument("--out", type=Path, default=None,
                    help="default runs/study_tabular (runs/study_tabular_quick with --quick)")
    ap.add_argument("--envs", default=None,
                    help="target env labels to keep, separated by ';' (or ',' when the "
                    "list has no ';'): an item equal to a label keeps that label only, "
                    "any other item every label containing it, e.g. 'CliffWalking,Taxi' or "
                    "'G(30,20), random r;Taxi'; default: all")
    ap.add_argument("--ac-iterations", type=int, default=None,
                    help="robust_ac/ac budget instead of their default (runs go to "
                    "runs/study_tabular_it<N> unless --out; not with --docs)")
    ap.add_argument("--ac-override", action="append", default=[], metavar="KEY=VALUE",
                    help="a Hydra override of the robust_ac/ac runs, e.g. "
                    "algo.lr_schedule=linear (repeatable; runs go to "
                    "runs/study_tabular_<overrides> unless --out; not with --docs)")
    ap.add_argument("--docs", action="store_true",
                    help="rewrite the study's generated block of docs/results.md")
    args = ap.parse_args(argv)
    if args.docs and (args.envs or args.ac_iterations or args.ac_override):
        ap.error("--docs writes the default study only (no --envs, --ac-iterations or "
                 "--ac-override)")
    bad = [o for o in args.ac_override if "=" not in o]
    if bad:
        ap.error(f"--ac-override takes KEY=VALUE, got {bad[0]!r}")
    name = "study_tabular_quick" if args.quick else "study_tabular"
    if args.ac_iterations is not None:
        name += f"_it{args.ac_iterations}"
    if args.ac_override:
        name += "_" + _slug("_".join(args.ac_override))
    budget = QUICK if args.quick else FULL
    if args.ac_iterations is not None:
        budget = replace(budget, iterations={**budget.iterations, "robust_ac":
                                             args.ac_iterations, "ac": args.ac_iterations})
    budget = replace(budget, ac_overrides=tuple(args.ac_override))
    envs = QUICK_TARGETS if args.quick else TARGET_ENVS
    if args.envs:
        envs = select_envs(args.envs, envs)
        if not envs:
            ap.error(f"--envs {args.envs!r} matches none of: "
                     + ", ".join(e.label for e in TARGET_ENVS))
    return args, args.out or ROOT / "runs" / name, budget, envs


def main(argv: list[str] | None = None) -> int:
    args, out, budget, envs = parse_args(argv)
    out.mkdir(parents=True, exist_ok=True)
    suite = QUICK_SUITE if args.quick else SUITE
    t0 = time.perf_counter()
    jobs: list[Job] = []
    if args.part in ("all", "targets"):
        jobs += target_jobs(envs, budget)
    if args.part in ("all", "robustness"):
        jobs += suite_jobs(suite, budget, out)
    stamp = out / "provenance.txt"  # where the runs were made (kept for later aggregations)
    if not stamp.exists():
        stamp.write_text(provenance() + "\n")
    res = run_all(jobs, out, args.jobs)
    parts: dict[str, str] = {"provenance": stamp.read_text().strip(), "jobs": str(args.jobs)}
    if budget.overrides("robust_ac"):
        parts["provenance"] += ("\n\n**Not the defaults:** robust_ac/ac ran with "
                                + ", ".join(f"`{o}`" for o in budget.overrides("robust_ac"))
                                + ".")
    data: dict[str, Any] = {}
    if args.part in ("all", "targets"):
        parts["targets"], data["targets"] = targets_table(envs, budget, res)
    if args.part in ("all", "robustness"):
        diag = suite_diagnoses(suite, budget, out)
        parts["suite"], data["suite"] = suite_tables(suite, budget, res, diag)
    text = markdown(parts, args.quick, sum(r["wall_s"] for r in res.values()), len(res))
    (out / "results.md").write_text(text + "\n")
    (out / "results.json").write_text(json.dumps(data, indent=1) + "\n")
    print(text)
    print(f"wall-clock of this call: {(time.perf_counter() - t0) / 60:.1f} min")
    if args.docs:
        print(f"wrote {update_docs(text)}")
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
