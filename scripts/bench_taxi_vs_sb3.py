"""Training seconds to a normalized score on Taxi: robust_ac vs Stable-Baselines3 PPO and A2C.

Every learner is scored by the same exact evaluator (``robust_ac.evaluation.Evaluator`` on
the run's Taxi-v4 model: the worst-case J at radius R, normalized between the uniform policy
and the robust optimum). For SB3 the action probabilities of all 500 states are read from
its policy network. Only training time is counted (set-up and evaluation are excluded for
all); a learner that does not reach the target by its cap is reported as such (a ratio
against it is then a lower bound). Torch runs on one thread for all.

robust_ac is built by ``robust_ac.build`` from the project's configs (``env=taxi`` and
``algo=robust_ac`` with their defaults), in three settings: the default model (MLP actor
and MLP critic over one-hot states), ``model=mlp_tabular`` (a Q-table critic) and
``env.observation=features`` (the default model over Taxi's decoded row, column, passenger
and destination, one-hot each: 19 inputs). SB3 runs with its default hyperparameters, 8
envs and gamma 0.9 (our model's discount), on gymnasium's Taxi-v4.

    pip install -e '.[bench]'      # stable-baselines3: a benchmark-only extra
    python scripts/bench_taxi_vs_sb3.py                        # everything, R = 0.1, target 0.9
    python scripts/bench_taxi_vs_sb3.py --cap 20 --only default,ppo    # a short check
    python scripts/bench_taxi_vs_sb3.py --variant mine="model=mlp_tabular algo.pairs=256"
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from hydra import compose, initialize_config_dir

from robust_ac.build import build, validate
from robust_ac.evaluation import Evaluator
from robust_ac.mdp import TabularMDP
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import seed_everything

# our settings: name -> Hydra overrides on top of env=taxi algo=robust_ac R=... seed=...
OURS = {"default": [], "mlp_tabular": ["model=mlp_tabular"],
        "features": ["env.observation=features"]}
SB3 = ("ppo", "a2c")


@dataclass
class Race:
    """One learner's run: training seconds until ``score >= target`` (None if never)."""

    name: str
    seconds_to_target: float | None = None
    train_seconds: float = 0.0  # wall-clock
    cpu_to_target: float | None = None
    cpu_seconds: float = 0.0  # this process's CPU time (stable on a shared machine)
    best_score: float = float("-inf")
    steps: int = 0  # iterations (ours) or env timesteps (SB3) trained
    steps_to_target: int | None = None
    curve: list[tuple[float, float]] = field(default_factory=list)  # (train seconds, score)

    def record(self, score: float, target: float) -> bool:
        """Log one evaluation; True once the target was reached."""
        self.curve.append((round(self.train_seconds, 3), round(score, 4)))
        self.best_score = max(self.best_score, score)
        if score >= target and self.seconds_to_target is None:
            self.seconds_to_target = self.train_seconds
            self.cpu_to_target = self.cpu_seconds
            self.steps_to_target = self.steps
        return self.seconds_to_target is not None

    def start(self) -> None:
        """Start the clocks (training begins)."""
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def stop(self) -> None:
        """Add the time since ``start`` to the training time."""
        self.train_seconds += time.perf_counter() - self._wall
        self.cpu_seconds += time.process_time() - self._cpu


def taxi_config(R: float, seed: int, overrides: Sequence[str]) -> Any:
    """The validated config of robust_ac on Taxi with ``overrides``."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=taxi", "algo=robust_ac", f"R={R}",
                                           f"seed={seed}", "threads=1", *overrides])
    return validate(cfg)


def run_ours(name: str, overrides: Sequence[str], R: float, target: float, cap_s: float,
             eval_every: int, seed: int) -> tuple[Race, TabularMDP]:
    """robust_ac as ``robust_ac.build`` wires it; scored every ``eval_every`` iterations."""
    cfg = taxi_config(R, seed, overrides)
    seed_everything(seed)
    run = build(cfg)
    assert run.mdp is not None  # Taxi has its exact model
    evaluator = Evaluator(run.mdp, R)
    label = " ".join(overrides) or "default model"
    race = Race(f"robust_ac {name} ({label}: {cfg.model.policy} actor, {cfg.model.critic} "
                f"critic, {cfg.env.observation} obs)")
    race.record(evaluator(run.algorithm.tables()["policy"])["robust/normalized_score"], target)
    while race.train_seconds < cap_s:
        race.start()
        for _ in range(eval_every):
            run.algorithm.update(race.steps)
            race.steps += 1
        race.stop()
        score = evaluator(run.algorithm.tables()["policy"])["robust/normalized_score"]
        if race.record(score, target):
            break
    return race, run.mdp


def run_sb3(algo: str, mdp: TabularMDP, R: float, target: float, cap_s: float,
            eval_every: int, seed: int, n_envs: int) -> Race:
    """SB3 ``algo`` (ppo | a2c) with its defaults, gamma = the model's, on Taxi-v4.

    The policy changes only in SB3's ``train()``, so it is scored at the start of a rollout
    (right after an update), once at least ``eval_every`` timesteps passed since the last
    score: the clock then holds the training time that produced exactly that policy.
    """
    import gymnasium as gym
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    evaluator = Evaluator(mdp, R)
    race = Race(f"SB3 {algo.upper()} (defaults, {n_envs} envs, gamma {mdp.gamma:g})")
    states = torch.arange(mdp.n_states)

    class Scorer(BaseCallback):
        """Exact score after updates; stops at the target or the cap."""

        def __init__(self) -> None:
            super().__init__()
            self.last_eval, self.stop = -eval_every, False

        def _on_training_start(self) -> None:
            race.start()

        def _on_rollout_start(self) -> None:
            race.stop()
            race.steps = self.num_timesteps
            if self.num_timesteps - self.last_eval >= eval_every:
                self.last_eval = self.num_timesteps
                policy: Any = self.model.policy
                with torch.no_grad():
                    obs, _ = policy.obs_to_tensor(states.numpy())
                    probs = policy.get_distribution(obs).distribution.probs
                score = evaluator(probs.to(torch.float64).cpu())["robust/normalized_score"]
                self.stop = race.record(score, target)
            self.stop = self.stop or race.train_seconds >= cap_s
            race.start()

        def _on_step(self) -> bool:
            return not self.stop

    cls = {"ppo": PPO, "a2c": A2C}[algo]
    env = make_vec_env(lambda: gym.make("Taxi-v4"), n_envs=n_envs, seed=seed)
    model = cls("MlpPolicy", env, gamma=mdp.gamma, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=10**10, callback=Scorer())
    return race


def _reached(race: Race) -> str:
    if race.seconds_to_target is None:
        return f"not reached in {race.train_seconds:.1f} s"
    return f"{race.seconds_to_target:.1f} s"


def _ratio(ppo: Race, race: Race, cpu: bool) -> str:
    mine = race.cpu_to_target if cpu else race.seconds_to_target
    if race is ppo or not mine:
        return "-"
    theirs = ppo.cpu_to_target if cpu else ppo.seconds_to_target
    if theirs is not None:
        return f"{theirs / mine:.1f}x"
    return f"> {(ppo.cpu_seconds if cpu else ppo.train_seconds) / mine:.1f}x (PPO capped)"


def report(races: dict[str, Race], target: float) -> str:
    """A markdown table: wall-clock and CPU seconds of training to the target, best score,
    and PPO's time over each learner's (wall-clock, CPU)."""
    ppo = races.get("ppo")
    lines = [f"| learner | training s to score {target:g} (wall) | CPU s | steps to target | "
             "best score | PPO / learner (wall) | PPO / learner (CPU) |",
             "|---|---|---|---|---|---|---|"]
    for race in races.values():
        cpu = "-" if race.cpu_to_target is None else f"{race.cpu_to_target:.1f}"
        steps = "-" if race.steps_to_target is None else str(race.steps_to_target)
        ratios = ("-", "-") if ppo is None else (_ratio(ppo, race, False),
                                                 _ratio(ppo, race, True))
        lines.append(f"| {race.name} | {_reached(race)} | {cpu} | {steps} | "
                     f"{race.best_score:.4f} | {ratios[0]} | {ratios[1]} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--R", type=float, default=0.1)
    parser.add_argument("--target", type=float, default=0.9)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", default=",".join([*OURS, *SB3]),
                        help=f"comma list of learners ({', '.join([*OURS, *SB3])}, or the "
                        "names of --variant)")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=OVERRIDES",
                        help="another robust_ac setting: Hydra overrides, space-separated")
    parser.add_argument("--cap", type=float, default=120.0,
                        help="training seconds per robust_ac setting")
    parser.add_argument("--sb3-cap", type=float, default=240.0, help="training seconds per SB3 run")
    parser.add_argument("--ours-eval-every", type=int, default=2, help="iterations")
    parser.add_argument("--sb3-eval-every", type=int, default=5000, help="timesteps")
    parser.add_argument("--sb3-envs", type=int, default=8)
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    ours = dict(OURS)
    for item in args.variant:
        name, _, overrides = item.partition("=")
        ours[name] = overrides.split()
    wanted = [w for w in args.only.split(",") if w]
    unknown = [w for w in wanted if w not in ours and w not in SB3]
    if unknown:
        parser.error(f"unknown learner(s) {unknown}; choose from {[*ours, *SB3]}")
    print(f"Taxi-v4, R={args.R}, target normalized score {args.target}", flush=True)
    races: dict[str, Race] = {}
    mdp = None
    for name in [w for w in wanted if w in ours]:
        races[name], mdp = run_ours(name, ours[name], args.R, args.target, args.cap,
                                    args.ours_eval_every, args.seed)
        print(f"  {races[name].name}: {_reached(races[name])}", flush=True)
    if mdp is None:
        mdp = build(taxi_config(args.R, args.seed, [])).mdp
        assert mdp is not None
    for name in [w for w in wanted if w in SB3]:
        races[name] = run_sb3(name, mdp, args.R, args.target, args.sb3_cap,
                              args.sb3_eval_every, args.seed, args.sb3_envs)
        print(f"  {races[name].name}: {_reached(races[name])}", flush=True)
    print(report(races, args.target))
    if args.json:
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()},
                                         "races": {k: asdict(r) for k, r in races.items()}},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
