"""Wall-clock to a mean return on classic control: robust-ac's learners vs Stable-Baselines3.

Both learners are scored by the same evaluator: the mean undiscounted return of the greedy
(arg-max / mean) action over ``--episodes`` episodes of the project's batched port of the env
(``robust_ac.envs.classic``, gymnasium's exact dynamics, proven transition by transition in
``tests/test_classic_envs.py``), run by ``robust_ac.evaluation.monte_carlo.nominal_returns``.
Only training time is counted (evaluation is excluded for both); both run torch on one
thread. The baseline (``--sb3 ppo``, the default, or ``--sb3 sac``) uses RL Zoo's tuned
hyperparameters for the env (``hyperparams/ppo.yml``, ``hyperparams/sac.yml``). Each race
prints the env steps beside the seconds, and the env steps per second of the whole
training loop (collection, replay and gradient steps; the SAC learners at one gradient
step per env step both).

    pip install -e '.[bench]'      # stable-baselines3: a benchmark-only extra
    python scripts/bench_classic_vs_sb3.py --ours algo=ppo                   # CartPole-v1, 475
    python scripts/bench_classic_vs_sb3.py --env Acrobot-v1 --ours algo=ppo  # target -100
    python scripts/bench_classic_vs_sb3.py --env Pendulum-v1 --ours algo=ppo # target -250
    python scripts/bench_classic_vs_sb3.py --ours algo=ac --target 475 --cap 300
    python scripts/bench_classic_vs_sb3.py --env Pendulum-v1 --sb3 sac --target -200 \
        --eval-every 5 --sb3-eval-every 1000 --ours algo=sac       # SAC vs SB3 SAC

``--ours`` are train.py overrides (the env's default algorithm without them). The targets
of the speed-up are 5x on CartPole, 3x on Acrobot and 1x on Pendulum (PPO), 2x on
Pendulum to -200 (SAC).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from torch import Tensor

from robust_ac.actions import FrozenPolicy
from robust_ac.build import build, validate
from robust_ac.envs.classic import CLASSIC
from robust_ac.evaluation.monte_carlo import nominal_returns

CONFIG_DIR = str(Path(__file__).resolve().parents[1] / "configs")
ENV_GROUPS = {"CartPole-v1": "cartpole", "Acrobot-v1": "acrobot", "Pendulum-v1": "pendulum",
              "MountainCar-v0": "mountaincar"}

# RL Zoo hyperparams/ppo.yml (CartPole-v1, Pendulum-v1), as of rl-baselines3-zoo 2.x
RL_ZOO_PPO: dict[str, dict[str, Any]] = {
    "CartPole-v1": {"n_envs": 8, "n_timesteps": 1e5, "n_steps": 32, "batch_size": 256,
                    "gae_lambda": 0.8, "gamma": 0.98, "n_epochs": 20, "ent_coef": 0.0,
                    "learning_rate": ("lin", 0.001), "clip_range": ("lin", 0.2)},
    "Pendulum-v1": {"n_envs": 4, "n_timesteps": 1e5, "n_steps": 1024, "gae_lambda": 0.95,
                    "gamma": 0.9, "n_epochs": 10, "ent_coef": 0.0, "learning_rate": 1e-3,
                    "clip_range": 0.2, "use_sde": True, "sde_sample_freq": 4},
    "Acrobot-v1": {"normalize": True, "n_envs": 16, "n_timesteps": 1e6, "n_steps": 256,
                   "gae_lambda": 0.94, "gamma": 0.99, "n_epochs": 4, "ent_coef": 0.0},
}

# RL Zoo hyperparams/sac.yml (Pendulum-v1: learning_rate 1e-3 over 20000 steps, every other
# key SB3's default: one env, buffer 1e6, batch 256, tau 0.005, learning_starts 100,
# train_freq 1, gradient_steps 1, ent_coef auto, net_arch [256, 256])
RL_ZOO_SAC: dict[str, dict[str, Any]] = {
    "Pendulum-v1": {"n_envs": 1, "n_timesteps": 2e4, "learning_rate": 1e-3},
}


@dataclass
class Race:
    """One learner's run: training seconds until ``score >= target`` (None if never)."""

    name: str
    steps_per_second: float = 0.0  # env steps per training second, the whole loop
    seconds_to_target: float | None = None
    steps_to_target: int | None = None
    train_seconds: float = 0.0
    best_score: float = float("-inf")
    curve: list[tuple[float, int, float]] = field(default_factory=list)  # (s, steps, score)

    def record(self, score: float, steps: int, target: float) -> bool:
        self.curve.append((round(self.train_seconds, 3), int(steps), round(score, 2)))
        self.best_score = max(self.best_score, score)
        if score >= target and self.seconds_to_target is None:
            self.seconds_to_target, self.steps_to_target = self.train_seconds, int(steps)
        return self.seconds_to_target is not None


def greedy_score(env_id: str, act: Callable[[Tensor], Tensor], episodes: int,
                 seed: int) -> float:
    """Mean undiscounted return of ``act`` (states -> actions) on a fresh batched env."""
    env = CLASSIC[env_id](generator=torch.Generator().manual_seed(seed))
    with torch.no_grad():
        returns = nominal_returns(env, act, episodes, 10_000,
                                  torch.Generator().manual_seed(seed))
    return float(returns.mean())


def run_ours(env_id: str, overrides: list[str], R: float, target: float, cap_s: float,
             eval_every: int, episodes: int, seed: int) -> Race:
    """robust_ac (or any algo) from the project's configs, through ``robust_ac.build``."""
    group = ENV_GROUPS[env_id]
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[f"env={group}", f"R={R}", f"seed={seed}",
                                           *overrides])
    cfg = validate(cfg)
    torch.manual_seed(seed)
    run = build(cfg)
    algo = run.algorithm
    label = " ".join([f"env={group}", f"algo={cfg.algo.name}", f"R={R}", *overrides])
    race = Race(f"robust-ac ({label})")
    t, steps = 0, 0
    while race.train_seconds < cap_s:
        start = time.perf_counter()
        for _ in range(eval_every):
            metrics = algo.update(t)
            steps = int(metrics["charts/total_env_steps"]) if "charts/total_env_steps" in \
                metrics else steps + int(metrics.get("charts/env_steps", 0))
            t += 1
        race.train_seconds += time.perf_counter() - start
        frozen = FrozenPolicy(algo.policy, run.env)

        def act(states: Tensor, frozen: FrozenPolicy = frozen) -> Tensor:
            return frozen.greedy(states)  # arg-max, or a Gaussian's clipped mean

        race.steps_per_second = steps / max(race.train_seconds, 1e-9)
        if race.record(greedy_score(env_id, act, episodes, seed + 1), steps, target):
            break
    print(f"  ours: {t} iterations, {steps} env steps", flush=True)
    return race


def ppo_hyperparams(env_id: str) -> tuple[int, int, dict[str, Any]]:
    """RL Zoo's PPO settings for ``env_id``: ``(n_envs, n_timesteps, PPO kwargs)``, its
    ``lin_<v>`` schedules as functions of SB3's remaining progress."""
    hp = dict(RL_ZOO_PPO[env_id])
    n_envs, n_timesteps = int(hp.pop("n_envs")), int(hp.pop("n_timesteps"))
    for key in ("learning_rate", "clip_range"):
        if isinstance(hp.get(key), tuple):
            v0 = hp[key][1]
            hp[key] = lambda progress, v0=v0: progress * v0  # RL Zoo's lin_<v0>
    return n_envs, n_timesteps, hp


def run_sb3(env_id: str, target: float, cap_s: float, eval_every_steps: int, episodes: int,
            seed: int, algo: str = "ppo") -> Race:
    """SB3 PPO or SAC with RL Zoo's hyperparameters; evaluated from a callback (time
    excluded)."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    if algo == "sac":
        hp = dict(RL_ZOO_SAC[env_id])
        n_envs, n_timesteps = int(hp.pop("n_envs")), int(hp.pop("n_timesteps"))
    else:
        n_envs, n_timesteps, hp = ppo_hyperparams(env_id)
    normalize = bool(hp.pop("normalize", False))
    race = Race(f"SB3 {algo.upper()} (RL Zoo {env_id}, {n_envs} envs)")
    vec = make_vec_env(env_id, n_envs=n_envs, seed=seed)
    if normalize:  # RL Zoo's normalize: true is VecNormalize (observations and rewards)
        from stable_baselines3.common.vec_env import VecNormalize

        vec = VecNormalize(vec, gamma=float(hp.get("gamma", 0.99)))
    cls = SAC if algo == "sac" else PPO
    model = cls("MlpPolicy", vec, seed=seed, device="cpu", verbose=0, **hp)
    clock = {"start": time.perf_counter(), "next": eval_every_steps}

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps < clock["next"]:
                return True
            race.train_seconds += time.perf_counter() - clock["start"]
            race.steps_per_second = self.num_timesteps / max(race.train_seconds, 1e-9)
            clock["next"] += eval_every_steps
            policy = self.model.policy

            def act(states: Tensor) -> Tensor:
                obs = env.observe(states).numpy().astype(np.float32)
                if normalize:
                    obs = vec.normalize_obs(obs)
                actions, _ = policy.predict(obs, deterministic=True)
                return torch.as_tensor(actions).reshape(len(states), *env.action_space.shape)

            done = race.record(greedy_score(env_id, act, episodes, seed + 1),
                               self.num_timesteps, target)
            clock["start"] = time.perf_counter()
            return not done and race.train_seconds < cap_s

    env = CLASSIC[env_id]()
    model.learn(total_timesteps=max(n_timesteps, 10**7) if cap_s else n_timesteps,
                callback=Evaluate())
    print(f"  sb3 {algo}: {model.num_timesteps} env steps", flush=True)
    return race


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CartPole-v1", choices=sorted(RL_ZOO_PPO))
    parser.add_argument("--sb3", default="ppo", choices=("ppo", "sac"),
                        help="the baseline (RL Zoo's settings)")
    parser.add_argument("--R", type=float, default=0.0)
    parser.add_argument("--target", type=float, default=None,
                        help="mean return to reach (default: 475 CartPole, -250 Pendulum)")
    parser.add_argument("--cap", type=float, default=600.0, help="training seconds cap each")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--eval-every", type=int, default=10, help="our iterations per eval")
    parser.add_argument("--sb3-eval-every", "--ppo-eval-every", type=int, default=4096,
                        help="the baseline's env steps per eval")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-sb3", "--skip-ppo", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="write the races here")
    parser.add_argument("--ours", nargs="*", default=[], help="Hydra overrides for ours")
    args = parser.parse_args()
    torch.set_num_threads(1)
    target = args.target if args.target is not None else {
        "CartPole-v1": 475.0, "Acrobot-v1": -100.0}.get(args.env, -250.0)
    races = [run_ours(args.env, args.ours, args.R, target, args.cap, args.eval_every,
                      args.episodes, args.seed)]
    if args.sb3 == "sac" and args.env not in RL_ZOO_SAC:
        parser.error(f"--sb3 sac: RL Zoo's SAC settings are here for {', '.join(RL_ZOO_SAC)}")
    if not args.skip_sb3:
        races.append(run_sb3(args.env, target, args.cap, args.sb3_eval_every, args.episodes,
                             args.seed, args.sb3))
    print(f"{args.env}: wall-clock (training only) to mean greedy return {target} over "
          f"{args.episodes} episodes, seed {args.seed}")
    for r in races:
        reached = (f"{r.seconds_to_target:.1f} s, {r.steps_to_target} env steps"
                   if r.seconds_to_target is not None else
                   f"not reached in {r.train_seconds:.0f} s (best {r.best_score:.1f})")
        print(f"  {r.name}: {reached}; {r.steps_per_second:.0f} env steps/s (training loop)")
    if len(races) == 2 and all(r.seconds_to_target for r in races):
        ours, sb3 = races
        assert ours.seconds_to_target and sb3.seconds_to_target
        goal = 2 if args.sb3 == "sac" else {"CartPole-v1": 5, "Acrobot-v1": 3}.get(args.env, 1)
        print(f"  speed-up: {sb3.seconds_to_target / ours.seconds_to_target:.1f}x "
              f"(target >= {goal}x)")
    if len(races) == 2:
        print(f"  env steps per second, ours / SB3: "
              f"{races[0].steps_per_second / max(races[1].steps_per_second, 1e-9):.2f}x")
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in races], indent=1))


if __name__ == "__main__":
    main()
