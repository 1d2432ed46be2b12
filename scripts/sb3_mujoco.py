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

With ``--out r.json`` the model is saved beside it (``r.zip``, and ``r.vecnormalize.pkl`` for
PPO); ``--model r.zip`` scores a saved model instead of training one. With ``--grid <name>``
(a 2-D ``configs/perturb`` grid) the greedy policy is also played over the grid as this
project's policies are (``robust_ac.evaluation.perturbed.grid_returns`` on the batched port,
``--grid-episodes`` episodes a point from the same start states, seed 0), and the JSON gets
the grid's average, worst point and every point's mean return.

    python scripts/sb3_mujoco.py --env Hopper-v5 --algo ppo --steps 1000000 --seed 0
    python scripts/sb3_mujoco.py --env Hopper-v5 --algo sac --steps 300000 --seed 0
    python scripts/sb3_mujoco.py --env Hopper-v5 --model r.zip --grid hopper_friction_mass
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


def load(path: Path, algo: str, env_id: str) -> tuple[Any, Any]:
    """A model saved by ``main`` (``path``: its ``.zip``) and its VecNormalize (PPO)."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    model = (PPO if algo == "ppo" else SAC).load(path, device="cpu")
    norm = None
    if algo == "ppo":
        norm = VecNormalize.load(str(path.with_suffix(".vecnormalize.pkl")),
                                 make_vec_env(env_id, n_envs=1))
        norm.training = False
    return model, norm


def grid_env(env_id: str, grid: str) -> tuple[Any, Any]:
    """The batched port of ``env_id`` (its configs/env file) and the ``Grid`` of a
    ``configs/perturb`` grid for it; ``ConfigError`` (one line) where either is missing."""
    import torch
    import yaml
    from omegaconf import OmegaConf

    from robust_ac.envs import make
    from robust_ac.errors import ConfigError
    from robust_ac.evaluation.grids import grid_axes, grid_dir, load_grid
    from robust_ac.evaluation.perturbed import Grid

    spec = load_grid(grid)
    if spec.get("env") != env_id:
        raise ConfigError(f"--grid {grid} is for {spec.get('env')}, not {env_id}")
    files = {p: yaml.safe_load(p.read_text()) for p in (grid_dir().parent / "env").glob("*.yaml")}
    ports = [p for p, c in files.items() if c.get("kind") == "mujoco" and c.get("name") == env_id]
    if len(ports) != 1:
        raise ConfigError(f"{env_id} has no batched port in configs/env to play a grid on")
    env = make(OmegaConf.load(ports[0]), float(files[ports[0]]["gamma"]), torch.Generator()).env
    axes = grid_axes(spec, grid)
    if spec.get("scale"):
        axes = {k: [v * float(env.params[k]) for v in vs] for k, vs in axes.items()}
    return env, Grid.of(**axes)


def grid_score(model: Any, norm: Any, env_id: str, grid: str, episodes: int) -> dict[str, Any]:
    """The greedy policy over a ``configs/perturb`` grid on the batched port of ``env_id``:
    the grid's average and worst point and each point's mean return (``perturb``'s record)."""
    import torch

    from robust_ac.evaluation.perturbed import GridResult, grid_returns

    env, g = grid_env(env_id, grid)

    def act(states: torch.Tensor) -> torch.Tensor:
        obs = env.observe(states).cpu().numpy()
        x = norm.normalize_obs(obs) if norm is not None else obs
        action, _ = model.predict(x, deterministic=True)
        return torch.as_tensor(action, dtype=torch.float64)

    gen = torch.Generator().manual_seed(0)
    returns = grid_returns(env, act, g.points, episodes, env.max_episode_steps, gen)
    res = GridResult(g, {"greedy": returns.numpy()})
    summary = res.summary()
    return {"grid_name": grid, "grid_average": summary["average"],
            "grid_worst": summary["worst"], "axes": {k: list(v) for k, v in g.axes.items()},
            "grid": [float(x) for x in res.mean()]}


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
    ap.add_argument("--out", type=Path, default=None,
                    help="a JSON file for the result (the model is saved beside it)")
    ap.add_argument("--model", type=Path, default=None,
                    help="score this saved model (.zip) instead of training one")
    ap.add_argument("--grid", default=None, help="also the greedy policy over this grid")
    ap.add_argument("--grid-episodes", type=int, default=10)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.episodes < 1 or args.grid_episodes < 1:
        ap.error("--steps, --episodes and --grid-episodes must be >= 1")
    if args.model is not None and not args.model.is_file():
        ap.error(f"--model {args.model}: no such file")
    if args.grid is not None:
        from robust_ac.errors import ConfigError

        try:
            grid_env(args.env, args.grid)  # checked before any training
        except ConfigError as err:
            ap.error(str(err))
    wall: float | None
    if args.model is None:
        model, norm, wall = train(args.env, args.algo, args.steps, args.seed)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            model.save(args.out.with_suffix(".zip"))
            if norm is not None:
                norm.save(str(args.out.with_suffix(".vecnormalize.pkl")))
    else:
        model, norm = load(args.model, args.algo, args.env)
        old = (json.loads(args.out.read_text()) if args.out is not None and args.out.exists()
               else {})
        wall = old.get("wall_s")  # the training's, where its record is at --out
    returns = score(model, norm, args.env, args.episodes)
    result: dict[str, Any] = {
        "env": args.env, "algo": f"sb3_{args.algo}", "seed": args.seed,
        "env_steps": int(model.num_timesteps), "wall_s": wall,
        "return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
        "episodes": args.episodes}
    trained = f"training {wall:.0f} s" if wall is not None else "training wall not known"
    print(f"{args.env} SB3 {args.algo.upper()} (RL Zoo's MuJoCo settings) seed {args.seed}: "
          f"mean return {result['return_mean']:.1f} ± {result['return_std']:.1f} over "
          f"{args.episodes} episodes; {result['env_steps']:,} env steps, {trained}")
    if args.grid is not None:
        result.update(grid_score(model, norm, args.env, args.grid, args.grid_episodes))
        print(f"over {args.grid} ({len(result['grid'])} points, {args.grid_episodes} episodes "
              f"each): average {result['grid_average']:.1f}, worst {result['grid_worst']:.1f}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
