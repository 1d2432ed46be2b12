"""Robust PPO's acceptance grid: defaults only, scored on gymnasium's own envs or exactly.

Deep envs (``--part deep``): each (env, algo, R) of ``DEEP`` trained with its defaults
(``python train.py env=<env> algo=<algo> R=<R> seed=<s>``), the saved policy played greedily
for 100 episodes of ``gymnasium.make(<id>)`` (``robust_ac.study.episode_returns``);
per row the median over seeds, the env steps and the training wall-clock of each run.
Tabular (``--part tabular``): the terminating MDPs of the tabular study where the robust and
the nominal optima differ (``scripts/study_tabular.py``'s signed T-Garnets, instances 1-3,
and machine replacement), robust_ppo and ppo at R in {0.1, 0.2}, the exact relative gap
``(J*_R - J) / |J*_R|`` of the worst-case J.

    python scripts/study_ppo.py --out runs/study_ppo --seeds 0,1,2          # both parts
    python scripts/study_ppo.py --part deep --only CartPole-v1 --seeds 3,4
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from study_tabular import machine_replacement, signed_garnet

from robust_ac.study import GYM_SEED, episode_returns, train_run


@dataclass(frozen=True)
class Row:
    """One acceptance row: a learner at a radius on an env, and its target."""

    env: str  # the env config (env=...)
    env_id: str
    algo: str
    R: float
    target: float  # the median over seeds must reach it (-inf: reported only)
    overrides: tuple[str, ...] = ()  # besides the defaults (e.g. gamma= of a comparison row)

    @property
    def label(self) -> str:
        extra = f" {' '.join(self.overrides)}" if self.overrides else ""
        return f"{self.env_id} {self.algo} R={self.R}{extra}"


# the trainer's own Monte-Carlo scoring kept small (the rows are scored on gymnasium's env;
# a worst-case J over 16 x 2 rollouts of a [128, 128] policy is minutes less per run)
SAC_EVAL = ("eval.starts=16", "eval.rollouts=2", "eval.candidates=16", "eval.episodes=10")
DEEP = (Row("cartpole", "CartPole-v1", "robust_ppo", 0.05, 475.0),
        Row("cartpole", "CartPole-v1", "robust_ppo", 0.1, 475.0),
        Row("cartpole", "CartPole-v1", "ppo", 0.0, 475.0),
        Row("acrobot", "Acrobot-v1", "robust_ppo", 0.05, -100.0),
        Row("acrobot", "Acrobot-v1", "ppo", 0.0, -100.0),
        Row("pendulum", "Pendulum-v1", "robust_ppo", 0.1, -250.0),
        Row("pendulum", "Pendulum-v1", "ppo", 0.0, -200.0),
        Row("pendulum", "Pendulum-v1", "sac", 0.0, -170.0, SAC_EVAL),
        Row("pendulum", "Pendulum-v1", "robust_sac", 0.1, -200.0, SAC_EVAL),
        Row("pendulum", "Pendulum-v1", "robust_sac", 0.2, -math.inf, SAC_EVAL),
        # is R = 0.2's return the robust optimum's? sac at discount γ(1-R) answers it:
        # scripts/study_robustness.py --learner sac (its discount check)
        # batched MuJoCo (robust_ac.envs.mujoco_batch), scored on gymnasium's own v5 env
        Row("inverted_pendulum", "InvertedPendulum-v5", "sac", 0.0, 950.0, SAC_EVAL),
        Row("inverted_pendulum", "InvertedPendulum-v5", "robust_sac", 0.05, 950.0, SAC_EVAL))
TABULAR_INSTANCES = {"T-Garnet 1": lambda: signed_garnet(1), "T-Garnet 2": lambda: signed_garnet(2),
                     "T-Garnet 3": lambda: signed_garnet(3), "machine": machine_replacement}


def run(overrides: list[str], out: Path) -> dict[str, Any]:
    """Train (or read back a finished run in ``out``) and return its summary."""
    return train_run(out, [*overrides, "progress=false"], fresh=False)[0]


def deep(rows: tuple[Row, ...], seeds: list[int], out: Path, episodes: int) -> list[str]:
    lines = ["| env | algo | R | target | median return | per seed | env steps | training wall "
             "| whole run |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        scores, walls, elapsed, steps = [], [], [], []
        tag = "".join(f"_{o}" for o in row.overrides if not o.startswith("eval."))
        for seed in seeds:
            run_dir = out / f"{row.env}_{row.algo}_R{row.R}{tag}_s{seed}"
            summary = run([f"env={row.env}", f"algo={row.algo}", f"R={row.R}",
                           f"seed={seed}", *row.overrides], run_dir)
            scores.append(float(np.mean(episode_returns(run_dir, episodes, GYM_SEED))))
            walls.append(float(summary["wall_s"]))
            elapsed.append(float(summary.get("elapsed_s", summary["wall_s"])))
            steps.append(int(summary.get("env_steps", 0)))
            print(f"  {row.label} seed {seed}: {scores[-1]:.1f} ({walls[-1]:.0f} s)", flush=True)
        median = statistics.median(scores)
        mark = "" if median >= row.target else " (**missed**)"
        target = f"≥ {row.target:g}" if math.isfinite(row.target) else "report"
        algo = " ".join([row.algo, *(o for o in row.overrides if not o.startswith("eval."))])
        lines.append(f"| {row.env_id} | {algo} | {row.R} | {target} | "
                     f"{median:.1f}{mark} | {', '.join(f'{s:.1f}' for s in scores)} | "
                     f"{statistics.median(steps):.3g} | "
                     f"{min(walls):.0f}-{max(walls):.0f} s | "
                     f"{min(elapsed):.0f}-{max(elapsed):.0f} s |")
    return lines


def tabular(out: Path, radii: tuple[float, ...] = (0.1, 0.2)) -> list[str]:
    lines = ["| instance | R | robust_ppo gap | ppo gap | robust_ppo wall |",
             "|---|---|---|---|---|"]
    for name, make in TABULAR_INSTANCES.items():
        path = out / f"{name.replace(' ', '_')}.npz"
        if not path.exists():
            out.mkdir(parents=True, exist_ok=True)
            np.savez(path, **make().to_numpy())
        for R in radii:
            gaps, wall = {}, 0.0
            for algo in ("robust_ppo", "ppo"):
                summary = run(["env=npz", f"env.path={path}", f"algo={algo}", f"R={R}",
                               "seed=0"], out / f"{path.stem}_{algo}_R{R}")
                gaps[algo] = float(summary["relative_gap"])
                wall = float(summary["wall_s"]) if algo == "robust_ppo" else wall
            print(f"  {name} R={R}: robust_ppo {gaps['robust_ppo']:.3%}, "
                  f"ppo {gaps['ppo']:.3%}", flush=True)
            lines.append(f"| {name} | {R} | {gaps['robust_ppo']:.3%} | {gaps['ppo']:.3%} | "
                         f"{wall:.0f} s |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/study_ppo"))
    parser.add_argument("--part", choices=("deep", "tabular", "all"), default="all")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--only", default=None, help="comma-separated gymnasium ids")
    parser.add_argument("--algos", default=None, help="comma-separated algorithms")
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    start = time.perf_counter()
    lines: list[str] = []
    if args.part in ("deep", "all"):
        rows = tuple(r for r in DEEP if (args.only is None or r.env_id in args.only.split(","))
                     and (args.algos is None or r.algo in args.algos.split(",")))
        lines += [*deep(rows, seeds, args.out, args.episodes), ""]
    if args.part in ("tabular", "all"):
        lines += tabular(args.out / "tabular")
    print("\n".join(lines))
    print(f"wall-clock of the whole command: {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
