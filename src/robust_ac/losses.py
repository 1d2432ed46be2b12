"""The learners' update formulas as pure functions (one home each, unit-tested alone).

``clipped_surrogate`` is PPO's clipped policy objective (Schulman et al. 2017, eq. 7), used by
robust PPO (``robust_ac.algos.ppo``) and by the actor-critic's clipped actor step
(``robust_ac.surrogates``); ``polyak_update`` is SAC's soft update of its target critics
(``robust_ac.algos.sac``). Robust GAE and the robust TD targets live in ``robust_ac.targets``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


def clipped_surrogate(ratio: Tensor, advantages: Tensor, clip: float) -> Tensor:
    """``min(r Â, clip(r, 1-ε, 1+ε) Â)`` elementwise (to be maximised): the probability
    ratio ``r = π_θ(a|s) / π_old(a|s)`` earns nothing once it leaves ``[1-ε, 1+ε]`` in the
    direction the advantage ``Â`` favours, and pays in full in the other."""
    return torch.min(ratio * advantages, ratio.clamp(1.0 - clip, 1.0 + clip) * advantages)


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """``θ̄ ← (1-τ) θ̄ + τ θ`` for every parameter of ``target`` and ``source`` (in place, one
    fused ``lerp`` over the parameter lists): the target network trails the source by a
    horizon of about ``1/τ`` steps."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
