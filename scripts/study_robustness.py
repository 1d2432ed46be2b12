#!/usr/bin/env python
"""The robustness study: a robust learner at several radii, its vanilla twin and SB3 PPO,
on CartPole-v1 and Pendulum-v1, scored by nominal return, Monte-Carlo worst-case J and return
under perturbed physics.

    python scripts/study_robustness.py --jobs 2            # the study (docs/results.md)
    python scripts/study_robustness.py --jobs 2 --docs     # ... and rewrite its docs section
    python scripts/study_robustness.py --jobs 2 --seeds 3 \
        --radii cartpole=0.05/0.1/0.2,pendulum=0.05/0.1/0.2     # as measured in docs/
    python scripts/study_robustness.py --seeds 3 --envs cartpole
    python scripts/study_robustness.py --quick             # a smoke run for CI, < 2 min
    python scripts/study_robustness.py --learner ppo --seeds 5 --no-ppo   # robust_ppo, ppo
    python scripts/study_robustness.py --learner sac --seeds 5 --no-ppo   # Pendulum only

``--learner`` picks the pair: ``alg4`` (the default: the paper's Alg. 4, ``robust_ac`` and
``ac``), ``ppo`` (``robust_ppo`` and ``ppo``) or ``sac`` (``robust_sac`` and ``sac``, Box
actions: Pendulum only). Below, ac / robust_ac stand for the pair's vanilla / robust learner.

Runs, per env (``configs/env/<env>.yaml``, the defaults only) and seed (0 .. ``--seeds``-1):

* ``algo=ac`` (vanilla: Alg. 4 at ``train_R = 0``; robust_ac at R = 0 is the same run);
* ``algo=robust_ac R=r`` for r in ``--radii`` (0.05, 0.1, 0.2);
* SB3 PPO with RL Zoo's tuned hyperparameters **and RL Zoo's budget** (1e5 env steps: the
  same budget in env steps as ours would be 1e7-1e8 steps, hours of PPO on this machine; its
  policy is exported into this project's ``policy.pt`` format, so every evaluation below
  is the same code for every method); skipped with a note when stable-baselines3 is not
  installed (``pip install -e '.[bench]'``);
* the discount check of docs/method.md §5: ``algo=ac env.gamma=γ(1-r)`` for each r (on
  CartPole's non-negative rewards, and on any env that cannot terminate, the robust optimum
  at (γ, R) is the vanilla optimum at γ(1-R)); on CartPole only for Alg. 4 (its Pendulum runs
  take 10-20 min each), on every env for the new learners.

The new learners' trainer-side scoring is kept small (``LEARNER_EVAL``): the study scores
every saved policy itself, with the evaluations below.

Every saved policy is then scored **greedily** (the arg-max action, a Gaussian's clipped
mean: the policy as deployed) by the same three evaluations:

1. the mean return of ``gym_episodes`` episodes of **gymnasium's own env**
   (``scripts/eval_gym.py``, seeds 10000...);
2. the Monte-Carlo worst-case J at every radius of ``--radii``, at the env's discount 0.99
   (``robust_ac.evaluation.monte_carlo.mc_worst_case``: 256 starts, 256 candidate states from
   the policy's own discounted visits, 16 rollouts each, 95 % interval; an optimistic
   adversary, docs/method.md §5);
3. the return under perturbed physics on the batched port
   (``robust_ac.evaluation.sweep.perturb_run``):
   CartPole ``length``, ``masspole``, ``force_mag``; Pendulum ``m``, ``l``; the grids of
   ``configs/perturb/`` (0.5x-2x in 16 values), 100 episodes each.

A run with a ``summary.json`` is not trained again and its evaluations are cached in the run
dir (``study_eval.json``), so an interrupted study continues where it stopped. Outputs under
``--out``: ``runs/<env>/<key>/``, ``figures/perturb_<env>_<param>.png``, ``results.md``,
``results.json``; ``--docs`` copies the figures to ``docs/figures/`` and rewrites the
section between this script's markers in ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from robust_ac import study
from robust_ac.study import GYM_SEED, Budget, env_steps, fmt, markdown_table, sb3

ROOT = Path(__file__).resolve().parents[1]
NOMINAL_GAMMA = 0.99
RADII = (0.05, 0.1, 0.2)
TABLE_FACTORS = (0.5, 0.8, 1.0, 1.5, 2.0)  # the perturbation table's columns (on the grids)
ENVS: dict[str, tuple[str, tuple[str, ...]]] = {  # env group: (gymnasium id, parameters)
    "cartpole": ("CartPole-v1", ("length", "masspole", "force_mag")),
    "pendulum": ("Pendulum-v1", ("m", "l")),
}
LEARNERS: dict[str, tuple[str, str]] = {  # --learner: (vanilla algo, robust algo)
    "alg4": ("ac", "robust_ac"), "ppo": ("ppo", "robust_ppo"), "sac": ("sac", "robust_sac")}
LEARNER_ENVS = {"alg4": ("cartpole", "pendulum"), "ppo": ("cartpole", "pendulum"),
                "sac": ("pendulum",)}
DISCOUNT_CHECK_ENVS = {"alg4": ("cartpole",), "ppo": ("cartpole", "pendulum"),
                       "sac": ("pendulum",)}
LEARNER_EVAL = ("eval.starts=16", "eval.rollouts=2", "eval.candidates=16", "eval.episodes=10")
SB3_PPO = "sb3_ppo"


def markers(learner: str) -> tuple[str, str]:
    """The lines around the section ``--docs`` rewrites in docs/results.md."""
    name = "study_robustness" if learner == "alg4" else f"study_robustness --learner {learner}"
    return (f"<!-- {name}: begin (generated by scripts/study_robustness.py --docs) -->",
            f"<!-- {name}: end -->")


FULL = Budget(False, 100, 100, None, 256, 256, 16)
QUICK = Budget(True, 2, 2, 3, 8, 8, 2)


# ---------------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class Job:
    """One training run: ``method`` a robust algo (at ``R``), a vanilla one (at ``gamma`` if
    given) or ``sb3_ppo``."""

    env: str
    method: str
    seed: int
    R: float = 0.0
    gamma: float | None = None

    @property
    def robust(self) -> bool:
        return self.method.startswith("robust_")

    @property
    def key(self) -> str:
        if self.robust:
            return f"{self.env}/{self.method}_R{self.R:g}_s{self.seed}"
        g = f"_g{self.gamma:g}" if self.gamma is not None else ""
        return f"{self.env}/{self.method}{g}_s{self.seed}"

    @property
    def label(self) -> str:
        if self.robust:
            return f"{self.method} R = {self.R:g}"
        if self.method == SB3_PPO:
            return "SB3 PPO (RL Zoo)"
        return self.method if self.gamma is None else f"{self.method} at γ = {self.gamma:g}"

    def overrides(self, quick: bool) -> list[str]:
        R = self.R if self.robust else RADII[1]  # vanilla: its summary's radius
        extra = () if self.method in LEARNERS["alg4"] else LEARNER_EVAL
        return study.train_overrides(self.env, self.method, R, self.seed, self.gamma, extra,
                                     quick)


def discount_check_gamma(R: float) -> float:
    """γ(1-R) at the env's discount, rounded as the docs print it."""
    return round(NOMINAL_GAMMA * (1.0 - R), 6)


def study_jobs(seeds: dict[str, int], radii: dict[str, list[float]], ppo: bool,
               discount_check: bool, learner: str = "alg4") -> list[Job]:
    """The study's runs (``seeds``, ``radii``: per env group) of ``learner``'s pair, seed by
    seed so that an interrupted study has every method at its first seeds, the slow family
    (Pendulum) first within a seed so that two workers stay busy."""
    vanilla, robust = LEARNERS[learner]
    order = sorted(seeds, key=lambda e: e != "pendulum")
    jobs: list[Job] = []
    for seed in range(max(seeds.values())):
        for env in order:
            if seed >= seeds[env]:
                continue
            jobs.append(Job(env, vanilla, seed))
            jobs += [Job(env, robust, seed, R) for R in radii[env]]
            if ppo:
                jobs.append(Job(env, SB3_PPO, seed))
            if discount_check and env in DISCOUNT_CHECK_ENVS[learner]:
                jobs += [Job(env, vanilla, seed, R, discount_check_gamma(R))
                         for R in radii[env]]
    return jobs


def parse_per_env(text: str, envs: Sequence[str], parse: Any) -> dict[str, Any]:
    """One value for every env (``5``) or per env (``cartpole=5,pendulum=3``); an env not
    named keeps the first named one's value."""
    if "=" not in text:
        return {e: parse(text) for e in envs}
    out: dict[str, Any] = {}
    for part in text.split(","):
        name, _, value = part.partition("=")
        if name.strip() not in envs:
            raise ValueError(f"{name.strip()!r} is not among --envs {', '.join(envs)}")
        out[name.strip()] = parse(value)
    first = next(iter(out.values()))
    return {e: out.get(e, first) for e in envs}


def parse_seeds(text: str, envs: Sequence[str]) -> dict[str, int]:
    """``--seeds``: ``5`` or ``cartpole=5,pendulum=3``."""
    return parse_per_env(text, envs, int)


def parse_radii(text: str, envs: Sequence[str]) -> dict[str, list[float]]:
    """``--radii``: ``0.05,0.1,0.2`` or per env ``cartpole=0.05/0.1/0.2,pendulum=0.1/0.2``."""
    def radii(value: str) -> list[float]:
        out = [float(r) for r in value.replace("/", ",").split(",")]
        if not out or not all(0.0 < r < 1.0 for r in out):
            raise ValueError(f"radii in (0, 1) expected, got {value!r}")
        return out

    if "=" not in text:
        return {e: radii(text) for e in envs}
    return parse_per_env(text, envs, radii)


# ------------------------------------------------------------------------------ training
def _script(name: str) -> ModuleType:
    """``scripts/<name>.py`` as a module (scripts/ is not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def export_sb3_policy(model: Any, env_id: str) -> Any:
    """SB3's ``MlpPolicy`` actor as this project's policy (``robust_ac.study.sb3``)."""
    return sb3.export_policy(model)


def train_ppo(job: Job, run_dir: Path, quick: bool) -> dict[str, Any]:
    """SB3 PPO with RL Zoo's settings and budget; the policy exported into ``run_dir``
    with a ``config.yaml`` of the env (what the evaluators read)."""
    from omegaconf import OmegaConf

    from robust_ac.policy_io import POLICY_FILE, save_policy
    from robust_ac.run_dir import CONFIG, SUMMARY

    env_id = ENVS[job.env][0]
    bench = _script("bench_classic_vs_sb3")
    zoo = {k: (f"lin_{v[1]}" if isinstance(v, tuple) else v)
           for k, v in bench.RL_ZOO_PPO[env_id].items()}
    n_envs, n_timesteps, hp = bench.ppo_hyperparams(env_id)
    if quick:
        n_timesteps = n_envs * int(hp["n_steps"])
    run_dir.mkdir(parents=True, exist_ok=True)
    model, wall = sb3.train_ppo(env_id, job.seed, n_envs, n_timesteps, hp)
    save_policy(run_dir / POLICY_FILE, sb3.export_policy(model), env_id)
    OmegaConf.save(study.compose_config([f"env={job.env}", f"seed={job.seed}", "progress=false"]),
                   run_dir / CONFIG)
    summary = {"algo": SB3_PPO, "env": env_id, "seed": job.seed, "wall_s": wall,
               "env_steps": int(model.num_timesteps), "rl_zoo": zoo}
    (run_dir / SUMMARY).write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def train_job(job: Job, out: Path, quick: bool) -> tuple[dict[str, Any], bool]:
    """Train ``job`` (or read its finished ``summary.json``): the summary, whether cached."""
    from robust_ac.run_dir import SUMMARY, read_summary

    run_dir = out / "runs" / job.key
    if job.method != SB3_PPO:  # train.py's config
        return study.train_run(run_dir, job.overrides(quick))
    if (run_dir / SUMMARY).exists():
        return read_summary(run_dir), True
    shutil.rmtree(run_dir, ignore_errors=True)  # an interrupted run starts again
    return train_ppo(job, run_dir, quick), False


# ---------------------------------------------------------------------------- evaluation
def grid_factors(env: str, param: str, n: int | None) -> list[float]:
    """The factors of ``configs/perturb/<env>_<param>.yaml``; ``n`` (quick): ``n`` evenly
    spaced from 0.5 to 2."""
    return study.grid_factors(f"{env}_{param}", n)


def evaluate(job: Job, run_dir: Path, radii: Sequence[float], budget: Budget) -> dict[str, Any]:
    """The three evaluations of a saved policy (cached in ``study_eval.json``)."""
    factors = {p: grid_factors(job.env, p, budget.perturb_values) for p in ENVS[job.env][1]}
    return study.score_run(run_dir, factors, radii, NOMINAL_GAMMA, budget)


def process(job: Job, out: Path, radii: Sequence[float], budget: Budget) -> dict[str, Any]:
    """Train (or read) one run and evaluate it: its record."""
    import torch

    torch.set_num_threads(1)
    summary, cached = train_job(job, out, budget.quick)
    run_dir = out / "runs" / job.key
    ev = evaluate(job, run_dir, radii, budget)
    steps = summary.get("env_steps") or env_steps(run_dir, int(summary.get("iterations", 0)))
    return {"key": job.key, "env": ENVS[job.env][0], "env_group": job.env,
            "method": job.method, "label": job.label, "R": job.R, "gamma": job.gamma,
            "seed": job.seed, "cached": cached, "wall_s": summary.get("wall_s"),
            "env_steps": steps, **{k: ev[k] for k in ("gym_mean", "gym_std", "worst_case",
                                                      "perturb")}}


def run_all(jobs: Sequence[Job], out: Path, radii: Sequence[float], budget: Budget,
            n_jobs: int) -> list[dict[str, Any]]:
    """Every job's record, in the jobs' order, ``n_jobs`` processes at a time."""
    finished = 0
    t0 = time.perf_counter()

    def done(job: Job, rec: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        state = "cached" if rec["cached"] else "trained"
        print(f"[{finished}/{len(jobs)} {time.perf_counter() - t0:6.0f}s] {rec['key']} "
              f"({state}, wall {rec['wall_s'] or 0:.0f}s): gymnasium {rec['gym_mean']:.1f}",
              flush=True)

    return study.run_jobs(process, jobs, out, radii, budget, n_jobs=n_jobs, done=done)


# ------------------------------------------------------------------------- aggregation
def groups(recs: Sequence[dict[str, Any]]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Records by env id, then by method label (in first-seen order)."""
    return {env: study.group_by(runs, lambda r: r["label"])
            for env, runs in study.group_by(recs, lambda r: r["env"]).items()}


def summary_rows(by_label: dict[str, list[dict[str, Any]]],
                 radii: Sequence[float]) -> list[dict[str, Any]]:
    """Per method: medians over seeds of the return, worst-case J, wall and env steps."""
    rows = []
    for label, runs in by_label.items():
        gym = [r["gym_mean"] for r in runs]
        rows.append({
            "label": label, "seeds": len(runs), "gym_median": statistics.median(gym),
            "gym_min": min(gym), "gym_max": max(gym),
            "worst_case_median": {f"{R:g}": statistics.median(
                r["worst_case"][f"{R:g}"]["J"] for r in runs) for R in radii},
            "wall_median": statistics.median(float(r["wall_s"] or 0.0) for r in runs),
            "env_steps_median": statistics.median(int(r["env_steps"] or 0) for r in runs)})
    return rows


def summary_table(rows: Sequence[dict[str, Any]], radii: Sequence[float]) -> str:
    head = ["method", "seeds", "gymnasium return, median [min, max]",
            *(f"worst-case J at R = {R:g}" for R in radii), "training wall (s)",
            "env steps (total)"]
    body = [[r["label"], str(r["seeds"]),
             f"{r['gym_median']:.1f} [{r['gym_min']:.1f}, {r['gym_max']:.1f}]",
             *(fmt(r["worst_case_median"][f"{R:g}"], ".2f") for R in radii),
             f"{r['wall_median']:.0f}", f"{r['env_steps_median']:.2g}"] for r in rows]
    return markdown_table(head, body)


def perturb_rows(by_label: dict[str, list[dict[str, Any]]], param: str) -> list[dict[str, Any]]:
    """Per method: the median over seeds of the mean return at each factor, and its band."""
    rows = []
    for label, runs in by_label.items():
        x = np.asarray(runs[0]["perturb"][param]["factors"])
        means = np.asarray([r["perturb"][param]["mean"] for r in runs])
        lo, med, hi = np.percentile(means, (5.0, 50.0, 95.0), axis=0)
        rows.append({"label": label, "factors": x.tolist(), "median": med.tolist(),
                     "p5": lo.tolist(), "p95": hi.tolist(), "min": float(med.min()),
                     "argmin": float(x[int(med.argmin())])})
    return rows


def perturb_table(rows: Sequence[dict[str, Any]]) -> str:
    head = ["method", *(f"{f:g}x" for f in TABLE_FACTORS), "min over the grid (at)"]
    body = [[r["label"], *(fmt(study.value_at(r["factors"], r["median"], f), ".0f")
                           for f in TABLE_FACTORS),
             f"{r['min']:.0f} ({r['argmin']:.1f}x)"] for r in rows]
    return markdown_table(head, body)


def plot_perturb(rows: Sequence[dict[str, Any]], env_id: str, param: str, path: Path) -> None:
    """Median over seeds of each method's mean return against the factor, 5-95 % bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.6, 3.6))
    for k, r in enumerate(rows):
        if " at γ = " in r["label"]:
            continue  # the discount check has its own table
        ax.plot(r["factors"], r["median"], color=f"C{k}", marker="o", ms=2.5, lw=1.4,
                label=r["label"])
        ax.fill_between(r["factors"], r["p5"], r["p95"], color=f"C{k}", alpha=0.12, lw=0)
    ax.axvline(1.0, color="grey", ls=":", lw=1)
    ax.set_xlabel(f"{param} (x its trained value)")
    ax.set_ylabel("mean return (greedy)")
    ax.set_title(f"{env_id}: {param} (median over seeds, 5-95 % band)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def discount_table(by_label: dict[str, list[dict[str, Any]]], radii: Sequence[float],
                   learner: str = "alg4") -> str:
    """The robust learner at (γ, R) against the vanilla one at γ(1-R): return and worst-case
    J at R, medians."""
    vanilla, robust = LEARNERS[learner]
    body = []
    for R in radii:
        g = discount_check_gamma(R)
        rob, van = by_label.get(f"{robust} R = {R:g}"), by_label.get(f"{vanilla} at γ = {g:g}")
        if not rob or not van:
            continue
        cells = []
        for runs in (rob, van):
            cells += [f"{statistics.median(r['gym_mean'] for r in runs):.1f}",
                      f"{statistics.median(r['worst_case'][f'{R:g}']['J'] for r in runs):.3f}"]
        body.append([f"{R:g}", f"{g:g}", *cells])
    head = ["R", "γ(1-R)", f"{robust} at (0.99, R): return", "worst-case J at R",
            f"{vanilla} at γ(1-R): return", "worst-case J at R"]
    return markdown_table(head, body) if body else ""


def markdown(recs: Sequence[dict[str, Any]], radii: Sequence[float], budget: Budget,
             notes: Sequence[str], figures: dict[tuple[str, str], str],
             learner: str = "alg4") -> str:
    train_min = sum(float(r["wall_s"] or 0.0) for r in recs) / 60
    lines = [
        f"Mode: **{'quick (a smoke run: not results)' if budget.quick else 'full'}**; "
        f"{len(recs)} runs, {train_min:.1f} min of training in all (the sum of the runs' "
        f"wall clocks). Greedy policies. Return: mean of {budget.gym_episodes} episodes of "
        f"gymnasium's own env (seeds {GYM_SEED}...), the median over seeds and its range. "
        "Worst-case J: Monte-Carlo at the env's discount 0.99, median over seeds.", ""]
    lines += [f"*{n}*" for n in notes]
    for env_id, by_label in groups(recs).items():
        lines += [f"#### {env_id}", "", summary_table(summary_rows(by_label, radii), radii), ""]
        env_group = next(r["env_group"] for r in recs if r["env"] == env_id)
        for param in ENVS[env_group][1]:
            lines += [f"Return under `{param}` (x its trained value; {budget.perturb_episodes} "
                      "episodes per value on the batched port, median over seeds):", "",
                      perturb_table(perturb_rows(by_label, param)), ""]
            if (env_id, param) in figures:
                lines += [f"![{env_id} {param}]({figures[(env_id, param)]})", ""]
        check = discount_table(by_label, radii, learner)
        if check:
            lines += ["The discount check (docs/method.md §5: on CartPole, and wherever the env "
                      "cannot terminate, the robust optimum at (γ, R) is the vanilla optimum at "
                      "γ(1-R)), medians over seeds:", "", check, ""]
    return "\n".join(lines)


def write_docs(text: str, figures_dir: Path, learner: str = "alg4") -> None:
    """Copy the figures to docs/figures/ and replace the learner's marked block of
    docs/results.md."""
    begin, end = markers(learner)
    prefix = "study_robustness_" if learner == "alg4" else f"study_robustness_{learner}_"
    dest = ROOT / "docs" / "figures"
    for png in figures_dir.glob("*.png"):
        shutil.copy(png, dest / f"{prefix}{png.name}")
    doc = ROOT / "docs" / "results.md"
    old = doc.read_text()
    if begin not in old or end not in old:
        raise SystemExit(f"docs/results.md has no {begin!r} ... {end!r} block")
    head, _, rest = old.partition(begin)
    _, _, tail = rest.partition(end)
    text = text.replace("](figures/", f"](figures/{prefix}")
    doc.write_text(f"{head}{begin}\n{text}\n{end}{tail}")


# ---------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a smoke run (< 2 min)")
    ap.add_argument("--learner", default="alg4", choices=sorted(LEARNERS),
                    help="the pair studied: alg4 (robust_ac, ac), ppo (robust_ppo, ppo), "
                    "sac (robust_sac, sac; Pendulum only)")
    ap.add_argument("--envs", default=None,
                    help=f"comma-separated env groups among {', '.join(ENVS)} (default: the "
                    "learner's, cartpole,pendulum; pendulum for sac)")
    ap.add_argument("--seeds", default="5",
                    help="seeds per method: N, or per env as cartpole=5,pendulum=3 (default 5)")
    ap.add_argument("--radii", default=",".join(f"{r:g}" for r in RADII),
                    help="robust_ac's training radii: 0.05,0.1,0.2 or per env as "
                    "cartpole=0.05/0.1/0.2,pendulum=0.1/0.2; every policy's worst-case J is "
                    "estimated at all of them")
    ap.add_argument("--no-ppo", action="store_true", help="leave SB3 PPO out")
    ap.add_argument("--no-discount-check", action="store_true",
                    help="leave out CartPole's ac at γ(1-R)")
    ap.add_argument("--jobs", type=int, default=1, help="processes (one torch thread each)")
    ap.add_argument("--out", type=Path, default=None,
                    help="default runs/study_robustness (alg4), runs/study_robustness_<learner>")
    ap.add_argument("--docs", action="store_true",
                    help="copy the figures to docs/ and rewrite the section in docs/results.md")
    args = ap.parse_args(argv)
    allowed = LEARNER_ENVS[args.learner]
    envs = [e.strip() for e in (args.envs or ",".join(allowed)).split(",") if e.strip()]
    bad = [e for e in envs if e not in allowed]
    if bad or not envs:
        ap.error(f"--envs: {bad or envs} not for --learner {args.learner}; allowed: "
                 f"{', '.join(allowed)}")
    try:
        train_radii = parse_radii(args.radii, envs)
    except ValueError as err:
        ap.error(f"--radii: {err}")
    radii = sorted({r for rs in train_radii.values() for r in rs})
    try:
        seeds = parse_seeds(args.seeds, envs)
    except ValueError as err:
        ap.error(f"--seeds: {err}")
    if min(seeds.values()) < 1 or args.jobs < 1:
        ap.error("--seeds and --jobs must be >= 1")
    if args.docs and args.quick:
        ap.error("--docs writes the docs from a full run; not with --quick")
    notes = []
    ppo = not args.no_ppo
    if ppo and not sb3.has_sb3():
        ppo = False
        notes.append("SB3 PPO left out: stable-baselines3 is not installed "
                     "(pip install -e '.[bench]').")
    if args.quick:
        seeds = {e: 1 for e in envs}
    budget = QUICK if args.quick else FULL
    out: Path = args.out or Path("runs/study_robustness" if args.learner == "alg4"
                                 else f"runs/study_robustness_{args.learner}")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = study_jobs(seeds, train_radii, ppo, not args.no_discount_check, args.learner)
    recs = run_all(jobs, out, radii, budget, args.jobs)
    figures: dict[tuple[str, str], str] = {}
    aggregated: dict[str, Any] = {}
    for env_id, by_label in groups(recs).items():
        group = next(r["env_group"] for r in recs if r["env"] == env_id)
        aggregated[env_id] = {"summary": summary_rows(by_label, radii), "perturb": {}}
        for param in ENVS[group][1]:
            rows = perturb_rows(by_label, param)
            aggregated[env_id]["perturb"][param] = rows
            name = f"perturb_{group}_{param}.png"
            plot_perturb(rows, env_id, param, out / "figures" / name)
            figures[(env_id, param)] = f"figures/{name}"
    text = markdown(recs, radii, budget, notes, figures, args.learner)
    (out / "results.md").write_text(text + "\n")
    (out / "results.json").write_text(json.dumps(
        {"quick": budget.quick, "radii": radii, "runs": recs, "aggregated": aggregated},
        indent=1) + "\n")
    if args.docs:
        write_docs(text, out / "figures", args.learner)
    print(text)
    print(f"wall-clock of this call: {(time.perf_counter() - t0) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
