"""Action sampling: ``a ~ π(.|s)`` for a batch of env states, by inverse CDF.

A policy is frozen for a phase (a TD run, a batch of rollouts). On an env whose states can
be enumerated (the tabular case, index or feature observations), ``FrozenPolicy``
computes the table ``π(a|s)`` once and each draw is a lookup in its row-wise CDF; otherwise
it evaluates the policy on ``env.observe(states)`` at each call. Both use one uniform per
copy, so the two paths draw the same actions from the same generator state.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from robust_ac.critics import Critic
from robust_ac.envs.protocol import BatchedEnv, Enumerable
from robust_ac.policies import GaussianPolicy, Policy


@dataclass(frozen=True)
class ActionSpace:
    """What the learners read of an env's action space: ``continuous`` (a Box) or not (a
    Discrete), ``n`` the number of actions (Discrete) or of dimensions (Box), and a Box's
    bounds ``low``/``high`` flattened (``None`` for a Discrete)."""

    continuous: bool
    n: int
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None

    @property
    def box(self) -> tuple[list[float], list[float]] | None:
        """The bounds as ``make_policy``'s ``box`` takes them (``None``: Discrete)."""
        if self.low is None or self.high is None:
            return None
        return list(self.low), list(self.high)


def action_space(space: gym.Space) -> ActionSpace:
    """The ``ActionSpace`` of a gymnasium ``Box`` or ``Discrete`` (anything else: ValueError)."""
    if isinstance(space, gym.spaces.Box):
        return ActionSpace(True, int(np.prod(space.shape)),
                           tuple(float(x) for x in space.low.reshape(-1)),
                           tuple(float(x) for x in space.high.reshape(-1)))
    if isinstance(space, gym.spaces.Discrete):
        return ActionSpace(False, int(space.n))
    raise ValueError(f"unsupported action space {space}: Box or Discrete")


def cdf_table(probs: Tensor) -> Tensor:
    """Row-wise cumulative action probabilities, the last column exactly 1."""
    cum = torch.cumsum(probs.detach().clamp(min=0.0), dim=-1)
    return cum / cum[..., -1:]


def inverse_cdf(cum: Tensor, u: Tensor) -> Tensor:
    """The index of each row's first CDF value above its uniform (B, A), (B, 1) -> (B,):
    ``searchsorted(cum, u, right=True)``, computed as the count of ``cum <= u`` (the same
    integers; batched ``searchsorted`` on short rows is ~30x slower)."""
    return (cum <= u).sum(1).clamp_(max=cum.shape[1] - 1)


def sample_from_cdf(cum: Tensor, generator: torch.Generator) -> Tensor:
    """One index per row of ``cum`` (B, A): ``a ~ π`` by inverse CDF."""
    u = torch.rand(cum.shape[0], 1, generator=generator, device=cum.device, dtype=cum.dtype)
    return inverse_cdf(cum, u)


def sample_actions(cum: Tensor, states: Tensor, generator: torch.Generator) -> Tensor:
    """``a ~ π(.|s)`` for each state index, from the CDF table ``cum`` (n, A) of ``cdf_table``."""
    u = torch.rand(states.shape[0], 1, generator=generator, device=cum.device,
                   dtype=cum.dtype)
    return inverse_cdf(cum[states], u)


def is_tabular(env: BatchedEnv) -> bool:
    """Whether ``env`` enumerates its states (a tabular env, whatever its observations)."""
    return isinstance(env, Enumerable)


def policy_table(policy: Policy, env: BatchedEnv) -> Tensor:
    """``π(a|s)`` over every state of a tabular env (n, A)."""
    if policy.index_input:
        return policy.matrix()
    assert isinstance(env, Enumerable)
    return policy.probs(env.observe(env.all_states()))


def critic_table(critic: Critic, env: BatchedEnv) -> Tensor:
    """``Q(s, a)`` over every state of a tabular env (n, A)."""
    if critic.index_input:
        return critic.table()
    assert isinstance(env, Enumerable)
    return critic.q(env.observe(env.all_states()))


class FrozenPolicy:
    """``π`` held fixed: ``probs(states)`` and ``sample(states)`` for states of ``env``.

    ``table`` (n, A), if given, is π over all states of a tabular env (else it is computed
    there); on other envs the policy is evaluated on observations, without gradient.
    """

    def __init__(self, policy: Policy | None, env: BatchedEnv,
                 table: Tensor | None = None) -> None:
        self.policy, self.env = policy, env
        self.table: Tensor | None = None
        self.cdf: Tensor | None = None
        self.continuous = bool(getattr(policy, "continuous", False))  # duck-typed policies too
        if not self.continuous and (table is not None or is_tabular(env)):
            if table is None:
                assert policy is not None
                with torch.no_grad():
                    table = policy_table(policy, env).detach()
            self.table, self.cdf = table, cdf_table(table)

    def probs(self, states: Tensor) -> Tensor:
        """``π(.|s)`` (B, A), no gradient."""
        if self.table is not None:
            return self.table[states]
        assert self.policy is not None
        with torch.no_grad():
            return self.policy.probs(self.env.observe(states)).detach()

    def sample(self, states: Tensor, generator: torch.Generator) -> Tensor:
        """``a ~ π(.|s)`` for each state (continuous: clipped to the Box, as executed)."""
        if self.cdf is not None:
            return sample_actions(self.cdf, states, generator)
        if self.continuous:
            policy = self.policy
            assert isinstance(policy, GaussianPolicy)
            return policy.clip(policy.sample_raw(self.env.observe(states), generator)[0])
        return sample_from_cdf(cdf_table(self.probs(states)), generator)

    def greedy(self, states: Tensor) -> Tensor:
        """The most likely action (continuous: the mean, clipped)."""
        if self.continuous:
            policy = self.policy
            assert isinstance(policy, GaussianPolicy)
            with torch.no_grad():
                return policy.clip(policy.mean(self.env.observe(states)))
        return self.probs(states).argmax(-1)


def explore(actions: Tensor, env: BatchedEnv, epsilon: float,
            generator: torch.Generator) -> Tensor:
    """``actions`` with each one replaced, with probability ``epsilon``, by a uniform draw
    from the env's action space (Discrete: uniform index; Box: uniform in its bounds)."""
    if epsilon <= 0.0:
        return actions
    n, device = actions.shape[0], actions.device
    swap = torch.rand(n, generator=generator, device=device, dtype=torch.float64) < epsilon
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        fresh = torch.randint(int(space.n), (n,), generator=generator, device=device)
        return torch.where(swap, fresh.to(actions.dtype), actions)
    assert isinstance(space, gym.spaces.Box), f"unsupported action space {space}"
    low = torch.as_tensor(space.low, dtype=actions.dtype, device=device)
    high = torch.as_tensor(space.high, dtype=actions.dtype, device=device)
    u = torch.rand(actions.shape, generator=generator, device=device, dtype=actions.dtype)
    return torch.where(swap.unsqueeze(-1), low + u * (high - low), actions)


_GAIN_FLOOR = 1e-10  # relative to max |Q|: states already greedy up to round-off stay put


def normalized_advantage(Q: Tensor, policy: Tensor) -> Tensor:
    """``Â(s,a) = max(-1, (Q(s,a) - V(s)) / g_s)`` (n, A), with ``V(s) = Σ_b π(b|s) Q(s,b)``
    and the greedy gain ``g_s = max_b Q(s,b) - V(s)``: the greedy action scores 1, actions
    worse than ``V - g`` score -1. 0 in states where ``π`` is greedy up to round-off
    (``g_s <= 1e-10 · max |Q|``). Invariant to scaling ``Q`` by any ``c > 0``.

    Every mirror step along ``Â`` (projected or exponentiated) moves mass only towards
    actions of higher ``Q`` in the stochastic-order sense, so ``Σ_a π'(a|s) Q(s,a) >= V(s)``
    in every state: the policy improves (the robust Bellman operator is monotone).
    """
    V = (policy * Q).sum(-1, keepdim=True)
    gain = Q.max(-1, keepdim=True).values - V
    floor = _GAIN_FLOOR * float(Q.abs().max())
    A = ((Q - V) / gain.clamp_min(1e-300)).clamp_min(-1.0)
    return torch.where(gain > floor, A, torch.zeros_like(A))
