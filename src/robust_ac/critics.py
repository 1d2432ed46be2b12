"""Critics ``Q_ζ(s, ·)`` over a finite state space: a Q table and an MLP over one-hot states.

Every critic maps a batch of state indices (B,) to one value per action (B, A) (``q``) and
gives its full (n, A) table (``table``), which robust TD needs for the worst value ``V*``
(paper Alg. 3) and the actor for ``V_t`` (Alg. 4).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from robust_ac.policies import mlp, mlp_over_states, one_hot

CRITICS = ("tabular", "mlp")


class Critic(nn.Module):
    """Base class: an action-value function ``Q_ζ(s, a)`` over ``n_states`` and ``n_actions``."""

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__()
        self.n_states, self.n_actions, self.dtype = n_states, n_actions, dtype

    def q(self, states: Tensor) -> Tensor:
        """``Q_ζ(s, ·)`` for each state in ``states`` (B,), shape (B, A)."""
        raise NotImplementedError

    def forward(self, states: Tensor) -> Tensor:
        return self.q(states)

    def table(self) -> Tensor:
        """The full table ``Q_ζ(s, a)``, shape (n, A)."""
        device = next(self.parameters()).device
        return self.q(torch.arange(self.n_states, device=device))


class TabularCritic(Critic):
    """``Q_ζ = ζ``, a Q table initialised to 0 (paper Alg. 5, §8.1)."""

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.values = nn.Parameter(torch.zeros(n_states, n_actions, dtype=dtype))

    def q(self, states: Tensor) -> Tensor:
        return self.values[states]

    def table(self) -> Tensor:
        return self.values


class MLPCritic(Critic):
    """``Q_ζ(s, ·) = MLP(one_hot(s))``; the paper's critic has one hidden layer of 20 (§7.3)."""

    def __init__(self, n_states: int, n_actions: int, hidden: tuple[int, ...] = (20,),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.net = mlp(n_states, n_actions, tuple(hidden), activation, dtype)

    def q(self, states: Tensor) -> Tensor:
        return mlp_over_states(self.net, states)

    def table(self) -> Tensor:
        return mlp_over_states(self.net)

    def q_one_hot(self, states: Tensor) -> Tensor:
        """``q`` computed literally as ``MLP(one_hot(s))`` (the reference for ``q``)."""
        return self.net(one_hot(states, self.n_states, self.dtype))


def make_critic(kind: str, n_states: int, n_actions: int, hidden: tuple[int, ...] = (20,),
                activation: str = "tanh", dtype: torch.dtype = torch.float64) -> Critic:
    """A critic of class ``kind`` in ``CRITICS`` (``hidden``/``activation``: the MLP only)."""
    if kind == "tabular":
        return TabularCritic(n_states, n_actions, dtype)
    if kind == "mlp":
        return MLPCritic(n_states, n_actions, tuple(hidden), activation, dtype)
    raise ValueError(f"critic must be one of {CRITICS}, got {kind!r}")
