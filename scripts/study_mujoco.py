#!/usr/bin/env python
"""The robustness study on batched MuJoCo: robust PPO at several radii, PPO, PPO with domain
randomisation, the discount check, optionally robust SAC and SAC, and SB3 PPO, on one env,
scored on gymnasium's own env and over a 2-D friction x mass grid (M2TD3's protocol).

    python scripts/study_mujoco.py  # Hopper, 3 seeds, 1M steps
    python scripts/study_mujoco.py --sac --sb3  # ... robust_sac, sac (300k), SB3 PPO, SB3 SAC
    python scripts/study_mujoco.py --env halfcheetah --grid halfcheetah_friction_mass
    python scripts/study_mujoco.py --quick  # a smoke run, < 3 min

Runs, per seed (``--seeds``), each ``python train.py env=<env> ...`` with the defaults and
``iterations=<--iterations>`` (123: 1,007,616 env steps with the box family's 32 x 256 rollout):

* ``ppo``: ``algo=ppo`` (R = the largest radius, for its logged worst-case J only);
* ``robust_ppo_R<r>``: ``algo=robust_ppo R=r`` for each r of ``--radii`` (0.01, 0.05);
* ``ppo_gamma<g>``: the discount check, ``algo=ppo env.gamma=γ(1-r)`` for each r: where
  nature's worst value is ⊥'s 0 (every value non-negative, as on Hopper) or the env cannot
  terminate, the robust optimum at (γ, R) is the nominal optimum at γ(1-R) (docs/method.md §2);
* ``ppo_dr``: ``algo=ppo env.randomize=<--grid>``, domain randomisation over the grid's box;
* with ``--sac``: ``robust_sac_R<r>`` at the largest radius and ``sac``,
  ``iterations=<--sac-iterations>`` (1500 x 4 copies x 50 steps = 300k env steps; ``sac``
  at ``--sac-seeds`` where given);
* with ``--sb3``: SB3 PPO at RL Zoo's MuJoCo settings and the same budget
  (``scripts/sb3_mujoco.py``), and with ``--sac`` also SB3 SAC at the SAC budget, the first
  seed, scored the same way (the saved SB3 model played over the grid on the batched port).

Every run is scored greedily (the Gaussian's clipped mean) on ``--episodes`` episodes of
gymnasium's own env (``scripts/eval_gym.py``) and on every point of ``--grid``
(``python -m robust_ac.tools.perturb grid=<grid> episodes=<--grid-episodes> worst_case=false``).
A run dir with a ``summary.json`` is not trained again, a score already written is not
computed again: an interrupted study continues. Outputs under ``--out``: the run dirs
(``<env>_<key>_s<seed>``), ``results.md`` (one row per method: per-seed return, median, env
steps, training wall-clock, the grid's average and worst case, median over seeds),
``results.json`` and ``<grid>.png`` (the heat maps, per method the median over seeds of each
point's mean return). The total wall-clock is printed at the end.

With ``--worst-case``, also each run's Monte-Carlo worst-case J at the largest radius and
γ, of its greedy policy, every run against ONE candidate set (8 visited states of each run's
policy, pooled: ``robust_ac.evaluation.common_worst_case``), so that the methods face the
same nature; a column of ``results.md`` (median over seeds), cached in
``worst_case_R<r>.json``. Where the env can terminate and every value is non-negative (Hopper,
Walker2d) nature's worst is ⊥ and the candidates do not matter; where it cannot
(HalfCheetah) they do.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.run_dir import SUMMARY, read_summary
from robust_ac.study import median, shared_worst_case

ROOT = Path(__file__).resolve().parents[1]
EVAL = ["eval.starts=16", "eval.rollouts=2", "eval.candidates=16", "eval.episodes=10",
        "progress=false"]  # the trainer's own scoring kept small: the study scores every run


def methods(args: argparse.Namespace, gamma: float) -> dict[str, list[str]]:
    """The study's methods: key -> train.py overrides (besides env, seed, iterations)."""
    top = max(args.radii)
    out: dict[str, list[str]] = {"ppo": ["algo=ppo", f"R={top:g}"]}
    for r in args.radii:
        out[f"robust_ppo_R{r:g}"] = ["algo=robust_ppo", f"R={r:g}"]
    if not args.no_discount_check:
        for r in args.radii:
            g = gamma * (1 - r)
            out[f"ppo_gamma{g:.6g}"] = ["algo=ppo", f"R={r:g}", f"env.gamma={g:.6g}"]
    out["ppo_dr"] = ["algo=ppo", f"R={top:g}", f"env.randomize={args.grid}"]
    if args.sac:
        sac_it = f"iterations={args.sac_iterations}"
        out[f"robust_sac_R{top:g}"] = ["algo=robust_sac", f"R={top:g}", sac_it]
        out["sac"] = ["algo=sac", f"R={top:g}", sac_it]
    return out


def seeds_of(args: argparse.Namespace, key: str) -> list[int]:
    """The seeds a method runs at: ``--sac-seeds`` for the ``sac`` baseline, else ``--seeds``."""
    return args.sac_seeds if key == "sac" and args.sac_seeds else args.seeds


def run(cmd: list[str], log: Path | None = None) -> None:
    """Run one command from the repository root; its output to ``log`` (or the console)."""
    print("+", " ".join(cmd), flush=True)
    if log is None:
        subprocess.run(cmd, cwd=ROOT, check=True)
    else:
        with log.open("w") as f:
            subprocess.run(cmd, cwd=ROOT, check=True, stdout=f, stderr=subprocess.STDOUT)


def train(run_dir: Path, env: str, seed: int, iterations: int, overrides: list[str]) -> None:
    """``train.py`` into ``run_dir`` unless it holds a finished run."""
    if (run_dir / SUMMARY).exists():
        return
    its = [] if any(o.startswith("iterations=") for o in overrides) else \
        [f"iterations={iterations}"]
    run([sys.executable, "train.py", f"env={env}", f"seed={seed}", *its, *overrides, *EVAL,
         f"hydra.run.dir={run_dir}"], run_dir.with_suffix(".log"))


def score(run_dir: Path, episodes: int, grid: str, grid_episodes: int) -> dict[str, Any]:
    """Training facts, the return on gymnasium's env and the grid's summary of one run."""
    gym_json = run_dir / "study_gym.json"
    if not gym_json.exists():
        run([sys.executable, "scripts/eval_gym.py", str(run_dir), "--episodes", str(episodes),
             "--json", str(gym_json)])
    stem = grid_stem(run_dir, grid)
    if not stem.with_suffix(".json").exists():
        run([sys.executable, "-m", "robust_ac.tools.perturb", f"run={run_dir}", f"grid={grid}",
             f"episodes={grid_episodes}", "worst_case=false"], run_dir / "study_grid.log")
    summary = read_summary(run_dir)
    record = json.loads(stem.with_suffix(".json").read_text())
    return {"return": json.loads(gym_json.read_text())["runs"][0]["mean"],
            "env_steps": summary["env_steps"], "wall_s": summary["wall_s"],
            "grid_average": record["summary"]["average"],
            "grid_worst": record["summary"]["worst"],
            "axes": record["axes"],
            "grid": [p["greedy_mean"] for p in record["points"]]}


def grid_stem(run_dir: Path, grid: str) -> Path:
    """The stem of a run's outputs over ``grid`` (``perturb_<a>_<b>``, as perturb names them)."""
    from robust_ac.evaluation.grids import grid_axes, load_grid

    return run_dir / ("perturb_" + "_".join(grid_axes(load_grid(grid), grid)))


def sb3(out: Path, env_id: str, seed: int, steps: int, episodes: int, algo: str = "ppo",
        grid: str | None = None, grid_episodes: int = 10) -> dict[str, Any]:
    """SB3 PPO or SAC at RL Zoo's MuJoCo settings (``scripts/sb3_mujoco.py``), scored on
    gymnasium's env and, given ``grid``, over it; cached in ``out`` (the model beside it)."""
    path = out / f"sb3_{algo}_s{seed}.json"
    cmd = [sys.executable, "scripts/sb3_mujoco.py", "--env", env_id, "--algo", algo,
           "--steps", str(steps), "--seed", str(seed), "--episodes", str(episodes),
           "--out", str(path)]
    if grid is not None:
        cmd += ["--grid", grid, "--grid-episodes", str(grid_episodes)]
    if not path.exists():
        run(cmd)
    elif grid is not None and json.loads(path.read_text()).get("grid_name") != grid:
        if path.with_suffix(".zip").exists():  # score the saved model over the grid
            run([*cmd, "--model", str(path.with_suffix(".zip"))])
        else:
            print(f"{path.name}: no saved model to play over {grid} (delete the file to "
                  "train it again with one)", flush=True)
    r = json.loads(path.read_text())
    row = {"return": r["return_mean"], "env_steps": r["env_steps"], "wall_s": r["wall_s"]}
    if grid is not None and r.get("grid_name") == grid:
        row.update({k: r[k] for k in ("grid_average", "grid_worst", "axes", "grid")})
    return row


def worst_case(out: Path, dirs: dict[str, list[Path]], R: float) -> dict[str, list[float]]:
    """Every run's worst-case J at ``R`` against one candidate set
    (``robust_ac.study.shared_worst_case``, the first ``ppo`` run's discount); per method the
    runs' J, cached in ``out``."""
    return shared_worst_case(out / f"worst_case_R{R:g}.json", dirs, R)


def table(rows: dict[str, list[dict[str, Any]]]) -> str:
    """The markdown table: one row per method, medians over seeds."""
    with_J = any("worst_case_J" in runs[0] for runs in rows.values())
    lines = ["| method | return per seed | median return | env steps | training wall | "
             "grid average | grid worst |" + (" worst-case J |" if with_J else ""),
             "|-|-|-|-|-|-|-|" + ("-|" if with_J else "")]
    for key, runs in rows.items():
        rets = ", ".join(f"{r['return']:.1f}" for r in runs)
        walls = [r["wall_s"] for r in runs]
        wall = f"{min(walls):.0f}-{max(walls):.0f} s" if len(walls) > 1 else f"{walls[0]:.0f} s"
        avg = f"{median([r['grid_average'] for r in runs]):.1f}" if "grid" in runs[0] else "-"
        worst = f"{median([r['grid_worst'] for r in runs]):.1f}" if "grid" in runs[0] else "-"
        J = (f" {median([r['worst_case_J'] for r in runs]):.2f} |" if "worst_case_J" in runs[0]
             else " - |") if with_J else ""
        lines.append(f"| {key} | {rets} | {median([r['return'] for r in runs]):.1f} | "
                     f"{runs[0]['env_steps']:,} | {wall} | {avg} | {worst} |{J}")
    return "\n".join(lines)


def plot(rows: dict[str, list[dict[str, Any]]], path: Path, title: str) -> None:
    """Heat maps, one per method: the median over seeds of each point's mean return."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, runs in rows.items() if "grid" in runs[0]]
    a, b = list(rows[keys[0]][0]["axes"])
    ya, xb = rows[keys[0]][0]["axes"][a], rows[keys[0]][0]["axes"][b]
    maps = {k: np.median([r["grid"] for r in rows[k]], axis=0).reshape(len(ya), len(xb))
            for k in keys}
    top = max(float(m.max()) for m in maps.values())
    low = min(0.0, *(float(m.min()) for m in maps.values()))
    cols = min(4, len(keys))
    nrows = -(-len(keys) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.4 * cols + 1.2, 3.0 * nrows + 0.4),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, k in zip(axes.flat, keys, strict=False):
        im = ax.imshow(maps[k], origin="lower", aspect="auto", cmap="viridis", vmin=low, vmax=top,
                       extent=(xb[0], xb[-1], ya[0], ya[-1]))
        avg = median([r["grid_average"] for r in rows[k]])  # the table's grid average
        ax.set_title(f"{k} (grid average {avg:.0f})", fontsize=8)
        ax.set_xlabel(b, fontsize=8)
        ax.set_ylabel(a, fontsize=8)
    fig.colorbar(im, ax=axes, label="greedy return (median over seeds)")
    fig.suptitle(title, fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parse(argv: list[str] | None) -> tuple[argparse.Namespace, dict[str, Any], Path]:
    """The checked arguments, the env's config file and the output folder (made)."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--env", default="hopper", help="a configs/env MuJoCo file")
    ap.add_argument("--grid", default="hopper_friction_mass", help="a configs/perturb 2-D grid")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--radii", default="0.01,0.05")
    ap.add_argument("--iterations", type=int, default=123)
    ap.add_argument("--sac", action="store_true", help="also robust_sac and sac")
    ap.add_argument("--sac-iterations", type=int, default=1500)
    ap.add_argument("--sac-seeds", default=None,
                    help="the sac baseline's seeds (default: --seeds; fewer to save time)")
    ap.add_argument("--sb3", action="store_true",
                    help="also SB3 PPO (and SAC with --sac), first seed only")
    ap.add_argument("--no-discount-check", action="store_true")
    ap.add_argument("--worst-case", action="store_true",
                    help="also every run's worst-case J at the largest radius, one candidate set")
    ap.add_argument("--episodes", type=int, default=50, help="gymnasium episodes per run")
    ap.add_argument("--grid-episodes", type=int, default=10, help="episodes per grid point")
    ap.add_argument("--out", type=Path, default=None, help="default: runs/study_<env>")
    ap.add_argument("--quick", action="store_true", help="a smoke run (< 3 min)")
    args = ap.parse_args(argv)
    args.seeds = [int(s) for s in args.seeds.split(",")]
    args.radii = [float(r) for r in args.radii.split(",")]
    args.sac_seeds = [int(s) for s in args.sac_seeds.split(",")] if args.sac_seeds else None
    if args.quick:
        args.seeds, args.radii, args.iterations, args.sac_iterations = [0], [0.05], 2, 20
        args.sac_seeds = None
        args.episodes, args.grid_episodes = 2, 2
    import yaml  # the env's discount and gymnasium id, from its config file

    env_file = ROOT / "configs" / "env" / f"{args.env}.yaml"
    env_cfg = yaml.safe_load(env_file.read_text()) if env_file.exists() else {}
    if env_cfg.get("kind") != "mujoco":
        ap.error(f"--env {args.env}: not a batched MuJoCo env of configs/env "
                 "(hopper, walker2d, halfcheetah, inverted_pendulum)")
    if not (ROOT / "configs" / "perturb" / f"{args.grid}.yaml").exists():
        ap.error(f"--grid {args.grid}: no configs/perturb/{args.grid}.yaml")
    if not args.seeds or not args.radii or not all(0 < r < 1 for r in args.radii):
        ap.error("--seeds needs one seed or more, --radii radii in (0, 1)")
    out = (args.out or ROOT / "runs" / f"study_{args.env}{'_quick' if args.quick else ''}")
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    return args, env_cfg, out


def main(argv: list[str] | None = None) -> int:
    args, env_cfg, out = parse(argv)
    t0 = time.perf_counter()
    rows: dict[str, list[dict[str, Any]]] = {}
    dirs: dict[str, list[Path]] = {}
    for key, overrides in methods(args, float(env_cfg["gamma"])).items():
        for seed in seeds_of(args, key):
            d = out / f"{args.env}_{key}_s{seed}"
            train(d, args.env, seed, args.iterations, overrides)
            dirs.setdefault(key, []).append(d)
            rows.setdefault(key, []).append(score(d, args.episodes, args.grid,
                                                  args.grid_episodes))
    if args.worst_case:
        for key, Js in worst_case(out, dirs, max(args.radii)).items():
            for r, J in zip(rows[key], Js, strict=True):
                r["worst_case_J"] = J
    if args.sb3:
        for algo in ("ppo", "sac"):  # SB3's on our learner's budget
            if algo in rows:
                rows[f"sb3_{algo}"] = [sb3(out, env_cfg["name"], args.seeds[0],
                                           rows[algo][0]["env_steps"], args.episodes, algo,
                                           args.grid, args.grid_episodes)]
    wall = time.perf_counter() - t0
    text = (f"{env_cfg['name']}, seeds {args.seeds}, {args.episodes} greedy episodes of "
            f"gymnasium's env a run; grid {args.grid}, {args.grid_episodes} episodes a point "
            f"(median over seeds of each run's average and worst point)\n\n{table(rows)}\n")
    print(text)
    (out / "results.md").write_text(text)
    (out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    plot(rows, out / f"{args.grid}.png", f"{env_cfg['name']}: {args.grid}")
    print(f"wrote {out / 'results.md'}, {out / 'results.json'}, {out / (args.grid + '.png')}; "
          f"study wall-clock {wall:.0f} s (cached runs and scores are not redone)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
