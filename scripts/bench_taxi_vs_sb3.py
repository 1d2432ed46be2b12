"""Wall-clock to a normalized score on Taxi: our robust actor-critic vs Stable-Baselines3 A2C.

Both learners are scored by the same exact evaluator (``robust_ac.evaluation.Evaluator``: the
worst-case J at radius R, normalized between the uniform policy and the robust optimum). For
A2C the action probabilities of all 500 states are read from its policy network. Only
training time is counted (evaluation is excluded for both); SB3 is capped (then the reported
ratio is a lower bound). Torch runs on one thread for both.

    pip install -e '.[bench]'      # stable-baselines3: a benchmark-only extra
    python scripts/bench_taxi_vs_sb3.py                      # robust_ac, R = 0.1, target 0.9
    python scripts/bench_taxi_vs_sb3.py --ours algo=srac sigma=10 --R 0.15
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from robust_ac.algos import ALGORITHMS, RunContext
from robust_ac.config import register_configs, validate
from robust_ac.evaluation import Evaluator
from robust_ac.trainer import build_mdp

CONFIG_DIR = str(Path(__file__).resolve().parents[1] / "configs")
DEFAULT_OURS = ["algo=robust_ac", "model.critic=tabular"]


@dataclass
class Race:
    """One learner's run: training seconds until ``score >= target`` (None if never)."""

    name: str
    seconds_to_target: float | None = None
    train_seconds: float = 0.0
    best_score: float = float("-inf")
    curve: list[tuple[float, float]] = field(default_factory=list)  # (train seconds, score)

    def record(self, score: float, target: float) -> bool:
        self.curve.append((round(self.train_seconds, 3), round(score, 4)))
        self.best_score = max(self.best_score, score)
        if score >= target and self.seconds_to_target is None:
            self.seconds_to_target = self.train_seconds
        return self.seconds_to_target is not None


def run_ours(overrides: list[str], R: float, target: float, cap_s: float, eval_every: int,
             seed: int) -> Race:
    """Our algorithm from the project's configs; evaluated every ``eval_every`` iterations."""
    register_configs()
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=taxi", f"R={R}", f"seed={seed}", *overrides])
    validate(cfg)
    torch.manual_seed(seed)
    mdp = build_mdp(cfg)
    ctx = RunContext(mdp=mdp, R=R, sigma=float(cfg.sigma), seed=seed, iterations=10**9,
                     device=torch.device("cpu"), generator=torch.Generator().manual_seed(seed))
    algo = ALGORITHMS[cfg.algo.name](ctx, cfg.algo, cfg.model)
    evaluator = Evaluator(mdp, R)
    race = Race(f"ours ({' '.join(overrides)})")
    t = 0
    while race.train_seconds < cap_s:
        start = time.perf_counter()
        for _ in range(eval_every):
            algo.update(t)
            t += 1
        race.train_seconds += time.perf_counter() - start
        if race.record(evaluator(algo.policy_matrix())["robust/normalized_score"], target):
            break
    print(f"  ours: {t} iterations", flush=True)
    return race


def run_a2c(R: float, target: float, cap_s: float, eval_every: int, seed: int,
            n_envs: int) -> Race:
    """SB3 A2C (defaults, gamma 0.9 as our MDP) on gymnasium's Taxi-v4."""
    import gymnasium as gym
    from stable_baselines3 import A2C
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from robust_ac.envs import make_tabular

    mdp = make_tabular("taxi", gamma=0.9)
    evaluator = Evaluator(mdp, R)
    race = Race(f"SB3 A2C ({n_envs} envs)")
    states = torch.arange(mdp.n_states)

    class Scorer(BaseCallback):
        """Every ``eval_every`` steps: exact score of the A2C policy; stop at target/cap."""

        def __init__(self) -> None:
            super().__init__()
            self.last_eval, self.clock = 0, time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last_eval < eval_every:
                return True
            race.train_seconds += time.perf_counter() - self.clock
            self.last_eval = self.num_timesteps
            with torch.no_grad():
                obs, _ = self.model.policy.obs_to_tensor(states.numpy())
                probs = self.model.policy.get_distribution(obs).distribution.probs
            done = race.record(evaluator(probs.to(torch.float64).cpu())[
                "robust/normalized_score"], target)
            self.clock = time.perf_counter()
            return not done and race.train_seconds < cap_s

    env = make_vec_env(lambda: gym.make("Taxi-v4"), n_envs=n_envs, seed=seed)
    model = A2C("MlpPolicy", env, gamma=0.9, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=10**10, callback=Scorer())
    print(f"  A2C: {model.num_timesteps} timesteps", flush=True)
    return race


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--R", type=float, default=0.1)
    parser.add_argument("--target", type=float, default=0.9)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ours", nargs="*", default=DEFAULT_OURS,
                        help="Hydra overrides for our run (env=taxi and R are set)")
    parser.add_argument("--ours-cap", type=float, default=600.0, help="seconds")
    parser.add_argument("--ours-eval-every", type=int, default=10, help="iterations")
    parser.add_argument("--sb3-cap", type=float, default=600.0, help="seconds")
    parser.add_argument("--sb3-eval-every", type=int, default=5000, help="timesteps")
    parser.add_argument("--sb3-envs", type=int, default=8)
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args()
    torch.set_num_threads(1)

    print(f"Taxi-v4, R={args.R}, target normalized score {args.target}", flush=True)
    ours = run_ours(args.ours, args.R, args.target, args.ours_cap, args.ours_eval_every,
                    args.seed)
    a2c = run_a2c(args.R, args.target, args.sb3_cap, args.sb3_eval_every, args.seed,
                  args.sb3_envs)
    for race in (ours, a2c):
        reached = (f"{race.seconds_to_target:.1f} s" if race.seconds_to_target is not None
                   else f"not reached in {race.train_seconds:.0f} s")
        print(f"{race.name}: {reached} (best score {race.best_score:.4f})")
    if ours.seconds_to_target is None:
        print("ratio: undefined (our run did not reach the target)")
    elif a2c.seconds_to_target is None:
        print(f"ratio SB3/ours > {a2c.train_seconds / ours.seconds_to_target:.1f} "
              "(SB3 capped: a lower bound)")
    else:
        print(f"ratio SB3/ours = {a2c.seconds_to_target / ours.seconds_to_target:.1f}")
    if args.json:
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()},
                                         "ours": asdict(ours), "a2c": asdict(a2c)}, indent=1))


if __name__ == "__main__":
    main()
