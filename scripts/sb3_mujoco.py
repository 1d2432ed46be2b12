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
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.study.sb3 import (
    grid_env,
    grid_score,
    gym_returns,
    load_model,
    save_model,
    train_mujoco,
)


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
        model, norm, wall = train_mujoco(args.env, args.algo, args.steps, args.seed)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            save_model(model, norm, args.out)
    else:
        model, norm = load_model(args.model, args.algo, args.env)
        old = (json.loads(args.out.read_text()) if args.out is not None and args.out.exists()
               else {})
        wall = old.get("wall_s")  # the training's, where its record is at --out
    returns = gym_returns(model, norm, args.env, args.episodes)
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
