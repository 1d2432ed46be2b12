"""Score saved policies on gymnasium's OWN env (not the project's port): mean return.

Each run dir's ``policy.pt`` is loaded with ``robust_ac.load_policy`` and played for
``--episodes`` episodes of ``gymnasium.make(<the run's env id>)`` with SB3's
``predict(obs, deterministic=True)``; the per-run mean, std and the median over runs are
printed (and written as JSON with ``--json``).

    python scripts/eval_gym.py outputs/*/*_robust_ac_CartPole-v1_* --episodes 100

A run dir without a saved policy (an unfinished run, a model-based algorithm) is one line
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from robust_ac import load_policy


def episode_returns(run_dir: Path, episodes: int, seed: int,
                    deterministic: bool = True) -> list[float]:
    """Undiscounted returns of ``episodes`` episodes of gymnasium's own env."""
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=10_000, help="seed of the first episode")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = []
    for run in args.runs:
        try:
            ret = episode_returns(run, args.episodes, args.seed, not args.stochastic)
        except FileNotFoundError as err:
            print(f"eval_gym: {err}", file=sys.stderr)
            return 2
        summary = json.loads((run / "summary.json").read_text()) if (
            run / "summary.json").exists() else {}
        rows.append({"run": str(run), "mean": float(np.mean(ret)), "std": float(np.std(ret)),
                     "episodes": len(ret), "wall_s": summary.get("wall_s")})
        print(f"{run}: mean {rows[-1]['mean']:.1f}  std {rows[-1]['std']:.1f}  over "
              f"{len(ret)} episodes (training wall {summary.get('wall_s', float('nan')):.0f} s)")
    median = statistics.median(r["mean"] for r in rows)
    print(f"median over {len(rows)} runs of the mean return: {median:.1f}")
    if args.json:
        args.json.write_text(json.dumps({"runs": rows, "median": median}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
