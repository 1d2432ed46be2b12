#!/usr/bin/env python
"""The SB3 baseline on a gymnasium MuJoCo env: PPO or SAC with RL Zoo's MuJoCo settings,
trained for a given budget, then scored as this project's policies are (the deterministic
action, episodes of gymnasium's own env).

RL Zoo's ``hyperparams/ppo.yml`` gives its MuJoCo envs (Hopper, Walker2d, HalfCheetah are
commented entries inheriting ``mujoco-defaults``) ``normalize: true``, one env and 1e6 steps,
every other key SB3's default; ``hyperparams/sac.yml`` gives them ``learning_starts: 10000``,
one env, 1e6 steps, every other key SB3's default. Those are the settings used here, at the
``--steps`` budget. The return is the mean over ``--episodes`` episodes (seeds 10000...) with
the observation normalised by the frozen VecNormalize statistics (PPO).

    python scripts/sb3_mujoco.py --env Hopper-v5 --algo ppo --steps 1000000 --seed 0
    python scripts/sb3_mujoco.py --env Hopper-v5 --algo sac --steps 300000 --seed 0
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

GYM_SEED = 10_000


def train(env_id: str, algo: str, steps: int, seed: int) -> tuple[Any, Any, float]:
    """The trained model, its VecNormalize (None for SAC) and the training wall-clock."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = make_vec_env(env_id, n_envs=1, seed=seed)
    norm = None
    if algo == "ppo":
        norm = venv = VecNormalize(venv, gamma=0.99)
        model: Any = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    else:
        model = SAC("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                    learning_starts=10_000)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model, norm, time.perf_counter() - t0


def score(model: Any, norm: Any, env_id: str, episodes: int) -> list[float]:
    """Undiscounted returns of the deterministic action on gymnasium's own env."""
    env = gym.make(env_id)
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=GYM_SEED + k)
        total, done = 0.0, False
        while not done:
            x = norm.normalize_obs(obs[None]) if norm is not None else obs[None]
            action, _ = model.predict(x, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action[0])
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--out", type=Path, default=None, help="a JSON file for the result")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.episodes < 1:
        ap.error("--steps and --episodes must be >= 1")
    model, norm, wall = train(args.env, args.algo, args.steps, args.seed)
    returns = score(model, norm, args.env, args.episodes)
    result = {"env": args.env, "algo": f"sb3_{args.algo}", "seed": args.seed,
              "env_steps": int(model.num_timesteps), "wall_s": wall,
              "return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
              "episodes": args.episodes}
    print(f"{args.env} SB3 {args.algo.upper()} (RL Zoo's MuJoCo settings) seed {args.seed}: "
          f"mean return {result['return_mean']:.1f} ± {result['return_std']:.1f} over "
          f"{args.episodes} episodes; {result['env_steps']:,} env steps, training "
          f"{wall:.0f} s")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
