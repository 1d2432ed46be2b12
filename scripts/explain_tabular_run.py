"""Why a finished tabular robust_ac/ac run stops short of J*: the actor or the critic?

    python scripts/explain_tabular_run.py <run dir> [<run dir> ...]

For each run dir (a tabular actor-critic run: ``config.yaml``, ``checkpoint.pt``), the final
policy π and critic Q are compared with the exact robust ``Q^π`` at the training radius
(``robust_ac.mdp.robust_q``): the states where π could improve (``max_a Q^π(s,a) - V^π(s)``
above ``1e-3 max |V^π|``), in how many of them the critic's arg-max is the true one (then the
actor is what stopped), and in how many the policy is deterministic (``max_a π > 0.99``) on
another action. docs/notes/probe_history.md ("Probe: the mirror target fitted in logit space")
reads G(30,20) runs this way. Last, at the start states (``rho > 0``) where the actions'
exact values differ, the median of the critic's error ``max_a |Q - Q^π|`` over that spread
``max_a Q^π - min_a Q^π``: above 1 the critic cannot rank the actions where J is measured
(FrozenLake 8x8, where J* is about 1e-5, reads this way).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import torch

from robust_ac.actions import critic_table, policy_table
from robust_ac.build import build
from robust_ac.checkpoint import CHECKPOINT, load_checkpoint
from robust_ac.config import ConfigError
from robust_ac.mdp import robust_q
from robust_ac.trainer import load_run_config


@dataclass
class Explanation:
    """What the final policy and critic of one run get wrong, against the exact ``Q^π``."""

    n_states: int
    improvable: list[int]  # states where π is not greedy for its own exact robust Q
    critic_right: list[int]  # of those, the critic's arg-max is the true one
    stuck: list[int]  # of those, π plays another action with probability > 0.99
    critic_sup_error: float  # max |Q - Q^π| over all (s, a)
    start_error_over_spread: float  # median over start states of max_a|Q - Q^π| / spread of Q^π


def explain(run_dir: Path, tol: float = 1e-3) -> Explanation:
    """The ``Explanation`` of a finished tabular actor-critic run (raises ``ConfigError``)."""
    cfg = load_run_config(run_dir)
    run = build(cfg)
    if run.mdp is None or not hasattr(run.algorithm, "critic"):
        raise ConfigError(f"{run_dir} is not a tabular actor-critic run (robust_ac, ac, srac)")
    algo = run.algorithm
    algo.load_state_dict(load_checkpoint(Path(run_dir) / CHECKPOINT)["algorithm"])
    with torch.no_grad():
        pi = policy_table(algo.policy, run.env).to(torch.float64)
        Q = critic_table(algo.critic, run.env).to(torch.float64).detach()
    exact = robust_q(run.mdp, pi, float(cfg.algo.train_R), float(cfg.algo.train_sigma))
    V = (pi * exact).sum(-1)
    gain = exact.max(-1).values - V
    improvable = (gain > tol * float(V.abs().max())).nonzero().flatten().tolist()
    best, critic_best, played = exact.argmax(-1), Q.argmax(-1), pi.argmax(-1)
    right = [s for s in improvable if int(critic_best[s]) == int(best[s])]
    stuck = [s for s in improvable if float(pi[s].max()) > 0.99 and int(played[s]) != int(best[s])]
    error = (Q - exact).abs().max(-1).values
    spread = exact.max(-1).values - exact.min(-1).values
    start = (run.mdp.rho > 0) & (spread > 0)
    ratio = (torch.quantile(error[start] / spread[start], 0.5) if start.any()
             else torch.tensor(float("nan")))
    return Explanation(pi.shape[0], improvable, right, stuck, float(error.max()), float(ratio))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="finished tabular run directories")
    args = ap.parse_args(argv)
    for run_dir in args.runs:
        try:
            e = explain(run_dir)
        except (ConfigError, FileNotFoundError) as err:
            print(f"{run_dir}: {err}", file=sys.stderr)
            return 2
        print(f"{run_dir}: {len(e.improvable)} of {e.n_states} states improvable; the critic's "
              f"arg-max is the true one in {len(e.critic_right)}; the policy is stuck "
              f"(> 0.99) on another action in {len(e.stuck)}; max |Q - Q^pi| "
              f"{e.critic_sup_error:.3g}; at the start states the critic's error is "
              f"{e.start_error_over_spread:.3g} times the actions' spread")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
