"""Benchmark the vine (``robust_ac.sampler.vine_q``) against the literal per-copy vine.

The clipped step scores K = 4 drawn actions at each of 2,048 end states by H = 50-step
rollouts (the classic-control defaults). ``vine_q`` runs one rollout per distinct (state,
first action) and stops simulating a rollout once it terminates; the baseline,
``per_copy_vine``, steps every copy H times. Both get the same states, draws and random
numbers, so on these deterministic envs their scores agree (printed). Prints figures,
asserts nothing. A run dir (``policy.pt``) supplies a trained policy; without one the
policy is a fresh 64-64 MLP (the untrained start of a run).

    python scripts/bench_vine.py                                   # CartPole-v1, Acrobot-v1
    python scripts/bench_vine.py --run CartPole-v1=runs/<run dir> --repeats 5
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, cdf_table
from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.protocol import BatchedEnv
from robust_ac.policies import Policy, make_policy
from robust_ac.policy_io import load_policy
from robust_ac.sampler import geometric_horizons, rollout, vine_rollouts


def per_copy_vine(env: BatchedEnv, frozen: FrozenPolicy, critic: Callable[[Tensor], Tensor],
                  states: Tensor, actions: Tensor, gamma: float, R: float, v_star: float,
                  horizon: int, generator: torch.Generator) -> Tensor:
    """The vine computed literally (discrete actions): all K x B copies stepped H times,
    terminated ones too (masked), one uniform per state per step shared by its copies."""
    k, b = actions.shape
    s = states.repeat(k, 1)
    a = actions.reshape(-1)
    ret = torch.zeros(k * b, dtype=torch.float64)
    alive = torch.ones(k * b, dtype=torch.bool)
    for t in range(horizon):
        step = env.step(s, a)
        ret += torch.where(alive, (gamma * (1 - R)) ** t * (step.rewards + gamma * R * v_star),
                           0.0)
        alive &= ~step.terminated
        s = step.final_states
        if t < horizon - 1:
            cum = cdf_table(frozen.probs(s))
            u = torch.rand(b, 1, generator=generator, dtype=cum.dtype).repeat(k, 1)
            a = torch.searchsorted(cum, u, right=True).squeeze(1).clamp_(max=cum.shape[1] - 1)
    v_end = (frozen.probs(s) * critic(s)).sum(-1)
    ret += torch.where(alive, (gamma * (1 - R)) ** horizon * v_end, 0.0)
    return ret.view(k, b)


def _best(fn: Callable[[int], Tensor], repeats: int) -> tuple[float, Tensor]:
    """Best wall time of ``fn(repeat)`` over ``repeats`` runs, and its last result."""
    times, out = [], torch.empty(0)
    for r in range(repeats):
        t0 = time.perf_counter()
        out = fn(r)
        times.append(time.perf_counter() - t0)
    return min(times), out


def bench(env_id: str, policy: Policy, label: str, states: int, draws: int, horizon: int,
          repeats: int) -> None:
    """Time both vines on ``states`` end states of ``policy``'s own geometric rollouts."""
    env = CLASSIC[env_id](generator=torch.Generator().manual_seed(0))
    frozen = FrozenPolicy(policy, env)
    gen = torch.Generator().manual_seed(0)
    ends, _, _ = rollout(env, frozen, env.reset(states), geometric_horizons(states, 0.01, gen),
                         gen)
    cum = cdf_table(frozen.probs(ends))
    actions = torch.stack([torch.searchsorted(cum, torch.rand(states, 1, generator=gen,
                                                             dtype=cum.dtype)).squeeze(1)
                           .clamp_(max=cum.shape[1] - 1) for _ in range(draws)])
    n_actions = cum.shape[1]

    def critic(s: Tensor) -> Tensor:
        return torch.zeros(s.shape[0], n_actions, dtype=torch.float64)

    args = (0.99, 0.1, 0.0, horizon)
    t_old, q_old = _best(lambda r: per_copy_vine(env, frozen, critic, ends, actions, *args,
                                                 torch.Generator().manual_seed(r)), repeats)
    t_new, q_new = _best(lambda r: vine_rollouts(env, frozen, critic, ends, actions, *args,
                                                 torch.Generator().manual_seed(r))[0], repeats)
    distinct = int(sum((actions == a).any(0).sum() for a in range(n_actions)))  # pairs drawn
    print(f"{env_id:12s} {label:9s} per-copy {t_old * 1e3:7.0f} ms   vine_q {t_new * 1e3:6.0f} ms"
          f"   speed-up {t_old / t_new:5.1f}x   rollouts {distinct}/{draws * states}"
          f"   max |difference| {float((q_old - q_new).abs().max()):.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="CartPole-v1,Acrobot-v1")
    ap.add_argument("--run", action="append", default=[], metavar="ENV_ID=RUN_DIR",
                    help="a trained policy for an env (repeatable)")
    ap.add_argument("--states", type=int, default=2048)
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    runs = dict(r.split("=", 1) for r in args.run)
    for env_id in args.envs.split(","):
        env = CLASSIC[env_id]()
        torch.manual_seed(0)
        fresh = make_policy("mlp", env.obs_dim, int(env.action_space.n), (64, 64), "tanh",
                            index_input=False)
        bench(env_id, fresh, "untrained", args.states, args.draws, args.horizon, args.repeats)
        if env_id in runs:
            bench(env_id, load_policy(runs[env_id]).policy, "trained", args.states,
                  args.draws, args.horizon, args.repeats)


if __name__ == "__main__":
    main()
