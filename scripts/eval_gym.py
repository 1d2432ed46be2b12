"""Score saved policies on gymnasium's OWN env (not the project's port): mean return.

Each run dir's ``policy.pt`` is loaded with ``robust_ac.load_policy`` and played for
``--episodes`` episodes of ``gymnasium.make(<the run's env id>)`` with SB3's
``predict(obs, deterministic=True)``; the per-run mean and std are printed, then one row per
method: the runs grouped by env id and method (``algo.name``, ``algo.train_R`` of the run's
``config.yaml``, as ``robust_ac.tools.plot`` groups them), the median over their seeds of the mean
return and the seeds' min and max. ``--json`` writes the runs, the methods and ``median``
(the median over all runs where they are one method, else null).

    python scripts/eval_gym.py outputs/*/*_CartPole-v1_* --episodes 100

Returns print with four significant digits, and one decimal from 1000 on (0.851, -263.1,
9954.2); ``--json`` holds them in full.

A run dir without a saved policy (an unfinished run, a model-based algorithm) or with one
that cannot be loaded (an empty, truncated or foreign ``policy.pt``) is one line on stderr
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac import load_policy
from robust_ac.errors import ConfigError
from robust_ac.run_dir import CONFIG, Method, RunDirError, method_of, read_config
from robust_ac.study import episode_returns, group_by, median_range

__all__ = ["by_method", "episode_returns", "main", "number", "run_method"]


def number(x: float) -> str:
    """A return as printed: four significant digits, one decimal from 1000 on (0.851,
    -263.1, 9954.2)."""
    return f"{x:.1f}" if abs(x) >= 1000 else f"{x:.4g}"


def run_method(run_dir: Path, summary: dict[str, Any]) -> Method:
    """The run's method from its ``config.yaml`` (else from ``summary.json``'s keys)."""
    if (run_dir / CONFIG).exists():
        try:
            config = read_config(run_dir)
        except RunDirError:  # not YAML, or not a mapping
            config = {}
        if config:
            return method_of(config)
    return method_of({"algo": {"name": summary.get("algo", "?"),
                               "train_R": summary.get("train_R")}})


def by_method(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per (env id, method): the median, min and max over its runs' mean returns."""
    groups: dict[tuple[str, Method], list[dict[str, Any]]] = group_by(
        rows, lambda row: (row["env_id"], row["_method"]))
    out = []
    for (env_id, method), group in sorted(groups.items()):
        med, low, high = median_range([r["mean"] for r in group])
        out.append({"env_id": env_id, "method": method.label, "algo": method.algo,
                    "train_R": method.train_R, "median": med,
                    "min": low, "max": high, "n_seeds": len(group),
                    "seeds": [r["seed"] for r in group], "runs": [r["run"] for r in group]})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=10_000, help="seed of the first episode")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    for run in args.runs:
        try:
            ret = episode_returns(run, args.episodes, args.seed, not args.stochastic)
        except (FileNotFoundError, ConfigError) as err:  # no policy.pt, or an unreadable one
            print(f"eval_gym: {err}", file=sys.stderr)
            return 2
        summary = json.loads((run / "summary.json").read_text()) if (
            run / "summary.json").exists() else {}
        method = run_method(run, summary)
        rows.append({"run": str(run), "env_id": load_policy(run).env_id,
                     "method": method.label, "seed": summary.get("seed"),
                     "mean": float(np.mean(ret)), "std": float(np.std(ret)),
                     "episodes": len(ret), "wall_s": summary.get("wall_s"), "_method": method})
        print(f"{run}: {method.label}  mean {number(rows[-1]['mean'])}  "
              f"std {number(rows[-1]['std'])}  "
              f"over {len(ret)} episodes (training wall "
              f"{summary.get('wall_s', float('nan')):.0f} s)")
    methods = by_method(rows)
    for m in methods:
        print(f"{m['env_id']} {m['method']}: median over {m['n_seeds']} seed(s) of the mean "
              f"return {number(m['median'])} (min {number(m['min'])}, "
              f"max {number(m['max'])})")
    median = statistics.median(r["mean"] for r in rows) if len(methods) == 1 else None
    if args.json:
        for row in rows:
            del row["_method"]
        args.json.write_text(json.dumps({"runs": rows, "methods": methods, "median": median},
                                        indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
