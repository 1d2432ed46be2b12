"""Policy classes as ``nn.Module``s over a finite state space: direct, softmax and MLP.

Every policy maps a batch of state indices to action probabilities (``probs``) and gives
its full (n, A) table (``matrix``) for exact evaluation. Only the direct class is
constrained (each row in the simplex); ``project_`` restores that after a gradient step.
"""

from __future__ import annotations

import itertools

import torch
from torch import Tensor, nn

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                                           "sigmoid": nn.Sigmoid}


def project_simplex(x: Tensor) -> Tensor:
    """Euclidean projection of each row of ``x`` onto the probability simplex (sort-based)."""
    k = x.shape[-1]
    u = torch.sort(x, dim=-1, descending=True).values
    css = torch.cumsum(u, dim=-1) - 1.0
    idx = torch.arange(1, k + 1, dtype=x.dtype, device=x.device)
    cond = u - css / idx > 0
    rho = cond.to(x.dtype).cumsum(-1).argmax(-1, keepdim=True)  # last index where cond holds
    theta = css.gather(-1, rho) / (rho + 1).to(x.dtype)
    return torch.clamp(x - theta, min=0.0)


def one_hot(states: Tensor, n_states: int, dtype: torch.dtype) -> Tensor:
    """One-hot state features (B, n)."""
    return nn.functional.one_hot(states, n_states).to(dtype)


def mlp(n_in: int, n_out: int, hidden: tuple[int, ...], activation: str,
        dtype: torch.dtype) -> nn.Sequential:
    """A multilayer perceptron ``n_in -> hidden... -> n_out``."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    layers: list[nn.Module] = []
    sizes = (n_in, *hidden)
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b, dtype=dtype), ACTIVATIONS[activation]()]
    layers.append(nn.Linear(sizes[-1], n_out, dtype=dtype))
    return nn.Sequential(*layers)


def mlp_over_states(net: nn.Sequential, states: Tensor | None = None) -> Tensor:
    """``net(one_hot(s))`` for a batch of state indices (every state when ``None``).

    ``one_hot(s) @ W.T`` is column ``s`` of the first layer's weight: index it instead of
    multiplying by zeros.
    """
    first = net[0]
    weight = first.weight.T if states is None else first.weight.T[states]
    return net[1:](weight + first.bias)


class Policy(nn.Module):
    """Base class: a stochastic policy ``π_θ(a|s)`` over ``n_states`` and ``n_actions``."""

    constrained: bool = False

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__()
        self.n_states, self.n_actions, self.dtype = n_states, n_actions, dtype

    def probs(self, states: Tensor) -> Tensor:
        """``π(.|s)`` for each state in ``states`` (B,), shape (B, A)."""
        raise NotImplementedError

    def matrix(self) -> Tensor:
        """The full table ``π(a|s)``, shape (n, A)."""
        device = next(self.parameters()).device
        return self.probs(torch.arange(self.n_states, device=device))

    def project_(self) -> None:
        """Map the parameters back onto their constraint set (a no-op when unconstrained)."""

    def sample(self, states: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """One action per state, ``a ~ π(.|s)``."""
        with torch.no_grad():
            return torch.multinomial(self.probs(states), 1, generator=generator).squeeze(1)


class DirectPolicy(Policy):
    """``π(a|s) = θ[s, a]`` with ``θ`` in the product of simplices (paper §4); uniform start."""

    constrained = True

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.theta = nn.Parameter(torch.full((n_states, n_actions), 1.0 / n_actions, dtype=dtype))

    def probs(self, states: Tensor) -> Tensor:
        return self.theta[states]

    def matrix(self) -> Tensor:
        return self.theta

    @torch.no_grad()
    def project_(self) -> None:
        self.theta.copy_(project_simplex(self.theta))


class SoftmaxPolicy(Policy):
    """``π(.|s) = softmax(θ[s])`` (tabular softmax); uniform start."""

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.logits = nn.Parameter(torch.zeros(n_states, n_actions, dtype=dtype))

    def probs(self, states: Tensor) -> Tensor:
        return torch.softmax(self.logits[states], dim=-1)


class MLPPolicy(Policy):
    """``π(.|s) = softmax(MLP(one_hot(s)))``; the paper's actor has one hidden layer of 15."""

    def __init__(self, n_states: int, n_actions: int, hidden: tuple[int, ...] = (15,),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.net = mlp(n_states, n_actions, tuple(hidden), activation, dtype)

    def probs(self, states: Tensor) -> Tensor:
        return torch.softmax(mlp_over_states(self.net, states), dim=-1)

    def matrix(self) -> Tensor:
        return torch.softmax(mlp_over_states(self.net), dim=-1)


POLICIES = ("direct", "softmax", "mlp")


def make_policy(kind: str, n_states: int, n_actions: int, hidden: tuple[int, ...] = (15,),
                activation: str = "tanh", dtype: torch.dtype = torch.float64) -> Policy:
    """A policy of class ``kind`` in ``POLICIES``."""
    if kind == "direct":
        return DirectPolicy(n_states, n_actions, dtype)
    if kind == "softmax":
        return SoftmaxPolicy(n_states, n_actions, dtype)
    if kind == "mlp":
        return MLPPolicy(n_states, n_actions, tuple(hidden), activation, dtype)
    raise ValueError(f"policy must be one of {POLICIES}, got {kind!r}")
