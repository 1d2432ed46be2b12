"""The held-out suite (tests/heldout_envs.py) with our PPO defaults and SB3's PPO defaults at
the same budget: a table of env, ours (median and range over seeds), SB3 (the same), random,
and the wall-clock of each.

    PYTHONPATH=/path/to/sb3 python scripts/bench_heldout_vs_sb3.py --iterations 20 --seeds 0 1 2

Ours: ``train.py env=gym[_box] env.name=heldout_envs:<Id> algo=ppo iterations=I seed=S``
(the family's defaults otherwise; the greedy return of ``eval.episodes`` episodes, from the
run's summary.json; the Monte-Carlo worst case is cut short, it is not reported here). SB3:
``PPO("MlpPolicy", env, seed=S)`` with every default, trained for the env steps our run took,
scored on the same number of greedy (``deterministic=True``) episodes. Random: uniform
actions. stable-baselines3 is the optional extra ``[bench]`` (``pip install -e ".[bench]"``);
it is imported only when the SB3 column is run (``--skip-sb3`` runs without it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
EVAL = ["eval.rollouts=1", "eval.starts=2", "eval.candidates=2", "eval.tail=0.5",
        "progress=false", "threads=1"]


def suite() -> dict[str, tuple[Any, int, str]]:
    sys.path.insert(0, str(TESTS))
    import heldout_envs

    return heldout_envs.SUITE


def ours(env_id: str, config: str, seed: int, iterations: int | None, episodes: int,
         base: Path) -> tuple[float, int, float]:
    """Greedy return, env steps and wall-clock of our PPO defaults on ``env_id``."""
    run_dir = base / f"{env_id.replace('/', '_')}_s{seed}"
    args = [f"env={config}", f"env.name=heldout_envs:{env_id}", "algo=ppo", f"seed={seed}",
            f"eval.episodes={episodes}", f"hydra.run.dir={run_dir}", *EVAL]
    if iterations is not None:
        args.append(f"iterations={iterations}")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), env.get("PYTHONPATH")) if p)
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, str(REPO / "train.py"), *args], env=env,
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"error: train.py failed on {env_id}: {proc.stderr.strip()[-400:]}")
    summary = json.loads((run_dir / "summary.json").read_text())
    return float(summary["greedy_return_mean"]), int(summary["env_steps"]), wall


def episodes_return(env_id: str, act: Any, episodes: int, seed: int) -> float:
    """The mean undiscounted return of ``act(obs)`` over ``episodes`` episodes."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(seed)
    total = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=10_000 * seed + ep)
        ret, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs, env))
            ret += float(reward)
            done = terminated or truncated
        total.append(ret)
    return float(np.mean(total))


def sb3(env_id: str, seed: int, steps: int, episodes: int) -> tuple[float, float]:
    """Greedy return and wall-clock of SB3's PPO with its defaults after ``steps`` steps."""
    try:
        from stable_baselines3 import PPO
    except ImportError:
        raise SystemExit("error: stable-baselines3 is not installed; install the bench extra "
                         "with pip install -e \".[bench]\", or run with --skip-sb3") from None
    import gymnasium as gym

    started = time.perf_counter()
    model = PPO("MlpPolicy", gym.make(env_id), seed=seed, verbose=0, device="cpu")
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - started
    ret = episodes_return(env_id, lambda o, _: model.predict(o, deterministic=True)[0],
                          episodes, seed)
    return ret, wall


def cell(xs: list[float]) -> str:
    return f"{np.median(xs):.1f} [{min(xs):.1f}, {max(xs):.1f}]"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="*", help="ids of tests/heldout_envs.py (default: all)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--iterations", type=int, default=None,
                        help="our budget in iterations (default: the family's)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--skip-sb3", action="store_true")
    args = parser.parse_args(argv)
    table = suite()
    names = args.envs or list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        parser.error(f"unknown env {unknown[0]!r}; allowed: {', '.join(table)}")
    import torch

    torch.set_num_threads(1)
    print("| env | ours: greedy, median [range] | ours s | SB3 PPO: greedy | SB3 s | random "
          "| env steps |")
    print("|-|-|-|-|-|-|-|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            config = table[name][2]
            o, o_wall, s, s_wall, steps = [], [], [], [], 0
            for seed in args.seeds:
                ret, steps, wall = ours(name, config, seed, args.iterations, args.episodes,
                                        Path(tmp))
                o.append(ret)
                o_wall.append(wall)
                if not args.skip_sb3:
                    ret, wall = sb3(name, seed, steps, args.episodes)
                    s.append(ret)
                    s_wall.append(wall)
            rand = episodes_return(name, lambda _, env: env.action_space.sample(),
                                   args.episodes, 0)
            sb3_cells = (cell(s), f"{np.mean(s_wall):.0f}") if s else ("-", "-")
            print(f"| {name} | {cell(o)} | {np.mean(o_wall):.0f} | {sb3_cells[0]} | "
                  f"{sb3_cells[1]} | {rand:.1f} | {steps:,} |", flush=True)


if __name__ == "__main__":
    main()
