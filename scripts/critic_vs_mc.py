"""Is the critic right? Fit the TD critic for a fixed policy, compare with Monte Carlo.

For the initial policy of a composed run (a classic-control env with continuous actions:
the state's last column is the episode clock), run ``--rounds`` robust TD runs of
``algo.critic_steps`` updates, then at ``--states`` of the TD chains' states compare the
critic's ``Q(s, a)`` for ``a`` in ``--actions`` with Monte-Carlo returns (``--rollouts``
rollouts of ``--horizon`` steps, the time limit switched off, as the TD target bootstraps
through it). Prints the correlation and RMSE of the values and, what the actor step reads,
of the action differences ``Q(s, a_max) - Q(s, a_min)``::

    python scripts/critic_vs_mc.py env=pendulum algo=ac algo.critic_lr=0.0001

docs/notes/probe_history.md ("Pendulum-v1: the earlier probes") reports its output.
"""

from __future__ import annotations

import argparse

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy
from robust_ac.build import build
from robust_ac.envs.protocol import BatchedEnv
from robust_ac.tools.train import compose


def monte_carlo(env: BatchedEnv, policy: FrozenPolicy, states: Tensor, actions: Tensor,
                rollouts: int, horizon: int, generator: torch.Generator) -> Tensor:
    """Mean discounted return of taking ``actions`` at ``states``, then following π."""
    s, a = states.repeat(rollouts, 1), actions.repeat(rollouts, 1)
    ret = torch.zeros(s.shape[0], dtype=torch.float64)
    discount = 1.0
    for _ in range(horizon):
        s = s.clone()
        s[:, -1] = 0  # the clock: no time limit within the rollout
        step = env.step(s, a)
        ret += discount * step.rewards
        discount *= env.gamma
        s = step.final_states
        a = policy.sample(s, generator)
    return ret.view(rollouts, -1).mean(0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("overrides", nargs="*", help="train.py overrides (env=pendulum ...)")
    parser.add_argument("--rounds", type=int, default=20, help="TD runs of critic_steps each")
    parser.add_argument("--states", type=int, default=128)
    parser.add_argument("--rollouts", type=int, default=16)
    parser.add_argument("--horizon", type=int, default=600)
    parser.add_argument("--actions", type=float, nargs="+", default=[-2.0, 0.0, 2.0])
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = compose(args.overrides)
    run = build(cfg)
    learner = run.algorithm.learner  # type: ignore[attr-defined]
    env, critic = learner.env, learner.critic
    if not critic.continuous:
        raise SystemExit("critic_vs_mc: needs a continuous-action env (Q(s, a) with a in R^d)")
    frozen = FrozenPolicy(learner.policy, env)
    for _ in range(args.rounds):
        out = learner.td.run(frozen, int(cfg.algo.critic_steps))
    print(f"{args.rounds * int(cfg.algo.critic_steps)} TD updates, last value_loss "
          f"{out['losses/value_loss']:.3g}")
    states = learner.td.states[: args.states].clone()
    states[:, -1] = 0
    gen = torch.Generator().manual_seed(5)
    q_of: dict[float, Tensor] = {}
    mc_of: dict[float, Tensor] = {}
    for value in args.actions:
        actions = torch.full((states.shape[0], 1), value, dtype=torch.float64)
        with torch.no_grad():
            q_of[value] = critic.q_sa(env.observe(states), actions).double().view(-1)
        mc_of[value] = monte_carlo(env, frozen, states, actions, args.rollouts, args.horizon,
                                   gen)
        q, g = q_of[value], mc_of[value]
        corr = float(torch.corrcoef(torch.stack([q, g]))[0, 1])
        rmse = float((q - g).square().mean().sqrt())
        print(f"a={value:+g}: MC mean {float(g.mean()):9.2f}  Q mean {float(q.mean()):9.2f}  "
              f"corr {corr:.3f}  rmse {rmse:.2f}")
    lo, hi = min(args.actions), max(args.actions)
    dq, dg = q_of[hi] - q_of[lo], mc_of[hi] - mc_of[lo]
    corr = float(torch.corrcoef(torch.stack([dq, dg]))[0, 1])
    agree = float(((dq > 0) == (dg > 0)).double().mean())
    print(f"Q(s,{hi:+g}) - Q(s,{lo:+g}) vs MC: corr {corr:.3f}, sign agrees {agree:.0%}, "
          f"std {float(dq.std()):.2f} (MC {float(dg.std()):.2f})")


if __name__ == "__main__":
    main()
