"""Scoring a study's run: greedy episodes of gymnasium's own env, the return over a
perturbation grid on the batched port, the Monte-Carlo worst-case J (each run's own
candidates, or one candidate set shared by many runs) and a run's env steps; the slow
scores cached in the run dir beside the spec they were made with (``jobs.cached``)."""

from __future__ import annotations

import json
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.run_dir import METRICS, load_config, read_metrics
from robust_ac.study.jobs import cached

GYM_SEED = 10_000  # the seed of the first scoring episode on gymnasium's env


@dataclass(frozen=True)
class Budget:
    """How much evaluation each run of a study gets."""

    quick: bool
    gym_episodes: int
    perturb_episodes: int
    perturb_values: int | None  # None: the grid's own values
    mc_starts: int = 256
    mc_candidates: int = 256
    mc_rollouts: int = 16


def episode_returns(run_dir: Path, episodes: int, seed: int,
                    deterministic: bool = True) -> list[float]:
    """Undiscounted returns of ``episodes`` episodes of gymnasium's own env (the run's env
    id), the run's saved policy playing (``predict``), episode k from ``seed + k``."""
    import gymnasium as gym

    from robust_ac.policy_io import load_policy

    policy = load_policy(run_dir)
    env = gym.make(policy.env_id)
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, done = 0.0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return returns


def gym_eval(run_dir: Path, episodes: int) -> dict[str, Any]:
    """Mean and std of ``episodes`` greedy episodes of gymnasium's own env, cached in the
    run dir's ``study_gym.json``."""
    path, spec = run_dir / "study_gym.json", {"episodes": episodes, "seed": GYM_SEED}
    found = cached(path, spec)
    if found is None:
        returns = episode_returns(run_dir, episodes, seed=GYM_SEED)
        found = {"spec": spec, "returns": returns, "mean": float(np.mean(returns)),
                 "std": float(np.std(returns))}
        path.write_text(json.dumps(found) + "\n")
    return found


def grid_factors(name: str, n: int | None = None, first: Sequence[float] = ()) -> list[float]:
    """The factors of the scaled ``configs/perturb/<name>.yaml`` grid; ``n`` (a quick run):
    the first ``n`` of ``first`` instead, or ``n`` evenly spaced from 0.5 to 2 where
    ``first`` has fewer."""
    from robust_ac.evaluation.grids import linspace, load_grid

    grid = load_grid(name)
    assert grid.get("scale") is True, grid
    if n is not None:
        return list(first[:n]) if n <= len(first) else linspace(0.5, 2.0, n)
    if grid.get("linspace") is not None:
        return linspace(*grid["linspace"])
    return [float(v) for v in grid["values"]]


def perturb_means(run_dir: Path, factors: Mapping[str, list[float]],
                  episodes: int) -> dict[str, dict[str, Any]]:
    """Per parameter: its factors (of the trained value) and the greedy policy's mean return
    at each (``perturb_run`` on the batched port, seed 0)."""
    from robust_ac.evaluation.sweep import perturb_run

    out = {}
    for p, values in factors.items():
        sweep = perturb_run(run_dir, p, values, scale=True, episodes=episodes, seed=0)
        out[p] = {"factors": values, "mean": [float(x) for x in sweep.mean]}
    return out


def perturb_eval(run_dir: Path, factors: Mapping[str, list[float]],
                 episodes: int) -> dict[str, Any]:
    """``perturb_means``, cached in the run dir's ``study_perturb.json``."""
    path = run_dir / "study_perturb.json"
    spec = {"episodes": episodes, "factors": dict(factors), "seed": 0}
    found = cached(path, spec)
    if found is None:
        found = {"spec": spec, **perturb_means(run_dir, factors, episodes)}
        path.write_text(json.dumps(found) + "\n")
    return found


def worst_case(run_dir: Path, radii: Sequence[float], gamma: float,
               budget: Budget) -> dict[str, Any]:
    """The greedy policy's Monte-Carlo worst-case J at each radius and discount ``gamma``
    (its own visited states the candidates, 95 % interval), by ``f"{R:g}"``."""
    import torch

    from robust_ac.actions import FrozenPolicy
    from robust_ac.envs import make
    from robust_ac.evaluation.monte_carlo import mc_worst_case
    from robust_ac.policy_io import load_policy

    env_cfg = load_config(run_dir).env
    out: dict[str, Any] = {}
    for R in radii:
        generator = torch.Generator().manual_seed(0)
        env = make(env_cfg, gamma, generator).env
        frozen = FrozenPolicy(load_policy(run_dir).policy, env)
        res = mc_worst_case(env, frozen.greedy, float(R), starts=budget.mc_starts,
                            rollouts=budget.mc_rollouts, candidates=None,
                            sampled_candidates=budget.mc_candidates, max_steps=2000,
                            level=0.95, generator=generator, tail=1e-6)
        out[f"{R:g}"] = {"J": res.J, "ci": [res.ci_low, res.ci_high],
                         "candidates": res.n_candidates}
    return out


def score_run(run_dir: Path, factors: Mapping[str, list[float]], radii: Sequence[float],
              gamma: float, budget: Budget) -> dict[str, Any]:
    """The three scores of a saved policy, cached in the run dir's ``study_eval.json``:
    gymnasium's env (``gym_mean``, ``gym_std``), the ``worst_case`` J at each radius and
    the return over each parameter's ``factors`` (``perturb``)."""
    spec = {"gym_episodes": budget.gym_episodes, "gym_seed": GYM_SEED,
            "radii": [float(r) for r in radii], "mc": [budget.mc_starts, budget.mc_candidates,
                                                      budget.mc_rollouts],
            "perturb_episodes": budget.perturb_episodes, "factors": dict(factors)}
    path = run_dir / "study_eval.json"
    found = cached(path, spec)
    if found is not None:
        return found
    returns = episode_returns(run_dir, budget.gym_episodes, seed=GYM_SEED)
    result: dict[str, Any] = {
        "spec": spec, "gym_returns": returns, "gym_mean": float(np.mean(returns)),
        "gym_std": float(np.std(returns)),
        "worst_case": worst_case(run_dir, radii, gamma, budget),
        "perturb": perturb_means(run_dir, factors, budget.perturb_episodes)}
    path.write_text(json.dumps(result) + "\n")
    return result


# --worst-case of the MuJoCo study: the Monte-Carlo settings of one shared candidate set
COMMON_WORST_CASE: dict[str, Any] = {"starts": 64, "rollouts": 16, "sampled_candidates": 8,
                                     "max_steps": 2000, "level": 0.95, "tail": 1e-6, "seed": 0}


def shared_worst_case(path: Path, dirs: Mapping[str, list[Path]],
                      R: float) -> dict[str, list[float]]:
    """Every run's worst-case J at ``R`` against one candidate set (``common_worst_case``: 8
    visited states of each run's greedy policy, pooled), on the nominal env of the first
    run at its discount; per method the runs' J, cached at ``path`` (for these runs)."""
    names = {k: [d.name for d in ds] for k, ds in dirs.items()}
    if path.exists():
        old = json.loads(path.read_text())
        if old["runs"] == names:
            return dict(old["J"])
    import torch

    from robust_ac.envs import make
    from robust_ac.evaluation import common_worst_case
    from robust_ac.evaluation.perturbed import policy_act
    from robust_ac.policy_io import load_policy

    torch.set_num_threads(1)
    cfg = load_config(next(iter(dirs.values()))[0])
    env: Any = make(cfg.env, float(cfg.gamma), torch.Generator()).env
    flat = [d for ds in dirs.values() for d in ds]
    policies = [load_policy(d).policy for d in flat]
    makes = [lambda g, p=p: policy_act(p, env, "greedy", g) for p in policies]
    print(f"+ worst-case J at R = {R:g} of {len(flat)} runs, one candidate set", flush=True)
    res = iter(common_worst_case(env, makes, R, **COMMON_WORST_CASE))
    J = {k: [next(res).J for _ in ds] for k, ds in dirs.items()}
    path.write_text(json.dumps({"runs": names, "settings": COMMON_WORST_CASE, "J": J},
                               indent=1) + "\n")
    return J


def env_steps(run_dir: Path, iterations: int) -> int | None:
    """A run's total env steps: the mean ``charts/env_steps`` (one iteration's simulated
    transitions) over the iterations ``metrics.csv`` logged, times ``iterations`` (None if
    it logged none)."""
    if not (run_dir / METRICS).exists():
        return None
    _, rows = read_metrics(run_dir)
    logged = [row["charts/env_steps"] for row in rows.values() if "charts/env_steps" in row]
    return round(statistics.fmean(logged) * iterations) if logged else None
