"""Critics over observations: ``Q_ζ(o, ·)`` as a Q table (index observations) or an MLP, the
state-value net of PPO (``ValueNet``) and SAC's twin Q critics (``TwinQ``).

Every ``Critic`` maps a batch of observations to one value per action (B, A) (``q``). Over
index observations it also gives its full (n, A) table (``table``), from which robust TD
takes the worst value ``V*`` over all states (paper Alg. 3) and the actor ``V_t`` (Alg. 4).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from robust_ac.nets import EnsembleMLP, ObsMLP

CRITICS = ("tabular", "mlp")


class Critic(nn.Module):
    """Base class: an action-value function ``Q_ζ(o, a)`` over ``n_inputs`` observation
    features (the number of states for index observations) and ``n_actions``."""

    index_input: bool = True
    continuous: bool = False  # Q(o, a) of a continuous action (ContinuousCritic)

    def __init__(self, n_inputs: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__()
        self.n_states, self.n_actions, self.dtype = n_inputs, n_actions, dtype

    def q(self, obs: Tensor) -> Tensor:
        """``Q_ζ(o, ·)`` for each observation in ``obs`` (B,) or (B, n_inputs), shape (B, A)."""
        raise NotImplementedError

    def q_sa(self, obs: Tensor, actions: Tensor) -> Tensor:
        """``Q_ζ(o, a)`` (B,) for one action per observation."""
        return self.q(obs).gather(1, actions[:, None]).squeeze(1)

    def forward(self, obs: Tensor) -> Tensor:
        return self.q(obs)

    def table(self) -> Tensor:
        """The full table ``Q_ζ(s, a)``, shape (n, A) (index observations only)."""
        if not self.index_input:
            raise ValueError("a critic over feature observations has no state table")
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


class ScaledOutput(nn.Module):
    """``shift + scale * y`` of a network's output ``y``: the units a network critic works
    in (``set_value_scale``; 0 and 1, the identity, until set)."""

    shift: Tensor
    scale: Tensor

    def __init__(self, dtype: torch.dtype) -> None:
        super().__init__()
        self.register_buffer("shift", torch.zeros((), dtype=dtype))
        self.register_buffer("scale", torch.ones((), dtype=dtype))

    def forward(self, y: Tensor) -> Tensor:
        return self.shift + self.scale * y

    def set(self, shift: float, scale: float) -> None:
        """Values ``Q = shift + scale * MLP`` (``scale > 0``)."""
        if not scale > 0.0:
            raise ValueError(f"the value scale must be positive, got {scale}")
        self.shift.fill_(float(shift))
        self.scale.fill_(float(scale))


class MLPCritic(Critic):
    """``Q_ζ(o, ·) = shift + scale * MLP(o)``, ``o`` one-hot for index observations; the
    paper's critic has one hidden layer of 20 (§7.3); shift 0 and scale 1 unless set."""

    def __init__(self, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (20,),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64,
                 index_input: bool = True):
        super().__init__(n_inputs, n_actions, dtype)
        self.index_input = index_input
        self.net = ObsMLP(n_inputs, n_actions, tuple(hidden), activation, dtype, index_input)
        self.output = ScaledOutput(dtype)

    def q(self, obs: Tensor) -> Tensor:
        return self.output(self.net(obs))

    def table(self) -> Tensor:
        if not self.index_input:
            return super().table()
        return self.output(self.net())

    def q_one_hot(self, states: Tensor) -> Tensor:
        """``q`` computed literally as ``MLP(one_hot(s))`` (the reference for ``q``)."""
        return self.output(self.net.one_hot_forward(states))


class ContinuousCritic(Critic):
    """``Q_ζ(o, a) = shift + scale * MLP([o, a])`` for a Box action space of ``n_actions``
    dimensions (shift 0 and scale 1 unless set)."""

    continuous = True

    def __init__(self, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (64, 64),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64):
        super().__init__(n_inputs, n_actions, dtype)
        self.index_input = False
        self.net = ObsMLP(n_inputs + n_actions, 1, tuple(hidden), activation, dtype)
        self.output = ScaledOutput(dtype)

    def q_sa(self, obs: Tensor, actions: Tensor) -> Tensor:
        x = torch.cat([obs.to(self.dtype), actions.to(self.dtype).reshape(obs.shape[0], -1)],
                      dim=-1)
        return self.output(self.net(x).squeeze(-1))

    def q(self, obs: Tensor) -> Tensor:
        raise ValueError("a critic of continuous actions has no per-action table: use q_sa")


def make_critic(kind: str, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (20,),
                activation: str = "tanh", dtype: torch.dtype = torch.float64,
                index_input: bool = True, continuous: bool = False) -> Critic:
    """A critic of class ``kind`` in ``CRITICS`` (``hidden``/``activation``: the MLP only;
    the Q table needs index observations; ``continuous``: ``Q(o, a)`` of a Box action)."""
    if continuous:
        if kind != "mlp" or index_input:
            raise ValueError("continuous actions need the mlp critic over feature observations")
        return ContinuousCritic(n_inputs, n_actions, tuple(hidden), activation, dtype)
    if kind == "tabular" and not index_input:
        raise ValueError("critic 'tabular' is a table over states; this env's observations "
                         "are features: use the mlp critic")
    if kind == "tabular":
        return TabularCritic(n_inputs, n_actions, dtype)
    if kind == "mlp":
        return MLPCritic(n_inputs, n_actions, tuple(hidden), activation, dtype, index_input)
    raise ValueError(f"critic must be one of {CRITICS}, got {kind!r}")


class ValueNet(nn.Module):
    """A state-value critic ``V(o)`` (B,) over the policy's inputs (robust PPO's)."""

    def __init__(self, n_inputs: int, hidden: tuple[int, ...], activation: str,
                 dtype: torch.dtype, index_input: bool) -> None:
        super().__init__()
        self.net = ObsMLP(n_inputs, 1, hidden, activation, dtype, index_input)

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x).squeeze(-1)


class TwinQ(nn.Module):
    """``members`` critics ``Q_i(o, a)`` over the observation features and the normalised
    action, evaluated in one batched call (``robust_ac.nets.EnsembleMLP``): (members, B)
    (robust SAC's)."""

    def __init__(self, n_obs: int, n_actions: int, hidden: tuple[int, ...], activation: str,
                 dtype: torch.dtype, members: int = 2) -> None:
        super().__init__()
        self.net = EnsembleMLP(n_obs + n_actions, 1, hidden, activation, members, dtype)

    def forward(self, features: Tensor, actions: Tensor) -> Tensor:
        x = torch.cat([features.to(actions.dtype), actions], dim=-1)
        return self.net(x).squeeze(-1)
