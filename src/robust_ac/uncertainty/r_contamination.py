"""The R-contamination uncertainty set, reward form (docs/method.md §1; paper §2).

Nature picks ``(1-R) p(.|s,a) + R q`` for any ``q`` in the simplex over the states and, where
the MDP can terminate, the absorbing terminal outcome whose value is 0. With rewards the
adversary minimises, so the support function is ``(1-R) p·V + R · min V``. The smoothed form
(paper §5) replaces ``min`` by ``smin_σ(V) = -(1/σ) log Σ exp(-σ V)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor


def check_sigma(sigma: float) -> float:
    """Return ``sigma`` as a float after checking ``sigma > 0`` (``inf`` is the hard min)."""
    sigma = float(sigma)
    if math.isnan(sigma) or sigma <= 0:
        raise ValueError(f"sigma must be > 0 or inf (the hard min), got {sigma}")
    return sigma


def _with_terminal(V: Tensor, can_terminate: bool) -> Tensor:
    """Append the terminal outcome's value 0 along the last dimension where it exists."""
    if not can_terminate:
        return V
    return torch.cat([V, V.new_zeros(*V.shape[:-1], 1)], dim=-1)


def soft_min(V: Tensor, sigma: float, can_terminate: bool = False) -> Tensor:
    """``smin_σ(V) = -(1/σ) log Σ_s exp(-σ V(s))`` over the last dim (hard min at σ = inf)."""
    sigma = check_sigma(sigma)
    values = _with_terminal(V, can_terminate)
    if math.isinf(sigma):
        return values.min(dim=-1).values
    return -torch.logsumexp(-sigma * values, dim=-1) / sigma


def min_weights(V: Tensor, sigma: float, can_terminate: bool = False) -> Tensor:
    """Weights over the states of the (soft) worst case: ``∂ smin_σ(V) / ∂V``.

    Hard (σ = inf): one-hot at ``argmin V``, or all zeros when the terminal outcome (value 0)
    is strictly the worst. Soft: ``softmin(σ, V)`` over states and terminal outcome, the
    terminal weight dropped, so the weights sum to at most 1 (exactly 1 without termination).
    """
    sigma = check_sigma(sigma)
    values = _with_terminal(V, can_terminate)
    if math.isinf(sigma):
        w = torch.zeros_like(values)
        w.scatter_(-1, values.argmin(dim=-1, keepdim=True), 1.0)
    else:
        w = torch.softmax(-sigma * values, dim=-1)
    return w[..., : V.shape[-1]]


def worst_choice(V: Tensor, can_terminate: bool = False) -> tuple[Tensor, int | None]:
    """Nature's hard choice over the entries of ``V`` (1-d) and, where the env can terminate,
    ⊥ with value 0: ``(m, s)`` with ``m = min(0 if terminable, min V)`` and ``s = argmin V``,
    or ``s = None`` where ⊥ is strictly the worst (or ``V`` is empty). ``soft_min`` at
    σ = inf gives the same ``m``; ``min_weights`` puts its mass on the same ``s``."""
    if V.numel() == 0:
        return V.new_zeros(()), None
    s = int(V.argmin())
    if can_terminate and float(V[s]) > 0.0:
        return V.new_zeros(()), None
    return V[s], s


@dataclass(frozen=True)
class RContamination:
    """R-contamination set ``{(1-R) p + R q : q ∈ Δ(S ∪ {⊥})}`` with ``0 <= R < 1``."""

    R: float

    def __post_init__(self) -> None:
        R = float(self.R)
        if not 0.0 <= R < 1.0:
            raise ValueError(f"R must lie in [0, 1) (R = 1 leaves no nominal model), got {R}")
        object.__setattr__(self, "R", R)

    def worst_value(self, V: Tensor, sigma: float = math.inf,
                    can_terminate: bool = False) -> Tensor:
        """Nature's worst value ``min V`` (``min(0, min V)`` with termination), or its soft-min."""
        return soft_min(V, sigma, can_terminate)

    def worst_state(self, V: Tensor, can_terminate: bool = False) -> int | None:
        """``argmin_s V(s)``, or ``None`` when the terminal outcome (value 0) is the worst."""
        return worst_choice(V, can_terminate)[1]

    def support(
        self, P: Tensor, V: Tensor, sigma: float = math.inf, can_terminate: bool | None = None
    ) -> Tensor:
        """``σ_{s,a}(V) = (1-R) Σ_s' p(s'|s,a) V(s') + R · smin_σ(V)`` for every ``(s, a)``.

        ``P`` has shape (n, A, n); rows may sum to less than 1 (termination, value 0). By
        default the terminal outcome is in nature's choice set when some row is short.
        """
        if can_terminate is None:
            can_terminate = bool((P.sum(-1) < 1.0 - 1e-12).any())
        worst = self.worst_value(V, sigma, can_terminate)
        return (1.0 - self.R) * torch.einsum("sat,t->sa", P, V) + self.R * worst
