"""The update formulas of ``robust_ac.losses`` against values computed by hand, each with a
negative control: the planted mistake (``min`` for ``max`` in the clip, ``1-τ`` for ``τ``)
gives another number, which the same assertion rejects."""

from __future__ import annotations

import pytest
import torch
from torch import Tensor, nn

from robust_ac.losses import clipped_surrogate, polyak_update

# ratios and advantages that take every branch of the clip at ε = 0.2: inside the trust
# region, above it with Â > 0 (clipped), above it with Â < 0 (not clipped), below it with
# Â > 0 (not clipped), below it with Â < 0 (clipped)
RATIO = torch.tensor([1.1, 1.5, 1.5, 0.5, 0.5], dtype=torch.float64)
ADV = torch.tensor([2.0, 2.0, -2.0, 2.0, -2.0], dtype=torch.float64)
# by hand: min(r Â, clip(r, 0.8, 1.2) Â)
#   1.1 *  2 = 2.2  vs 1.1 *  2 = 2.2   -> 2.2
#   1.5 *  2 = 3.0  vs 1.2 *  2 = 2.4   -> 2.4
#   1.5 * -2 = -3.0 vs 1.2 * -2 = -2.4  -> -3.0
#   0.5 *  2 = 1.0  vs 0.8 *  2 = 1.6   -> 1.0
#   0.5 * -2 = -1.0 vs 0.8 * -2 = -1.6  -> -1.6
BY_HAND = [2.2, 2.4, -3.0, 1.0, -1.6]


def _matches_by_hand(values: Tensor) -> bool:
    return torch.allclose(values, torch.tensor(BY_HAND, dtype=torch.float64), atol=1e-12,
                          rtol=0.0)


def test_clipped_surrogate_is_the_hand_computed_min() -> None:
    assert _matches_by_hand(clipped_surrogate(RATIO, ADV, 0.2))


def test_clipped_surrogate_check_rejects_max_for_min() -> None:
    """Negative control: the same check fails for the formula with ``max``."""
    mutated = torch.max(RATIO * ADV, RATIO.clamp(0.8, 1.2) * ADV)
    assert mutated.tolist() == pytest.approx([2.2, 3.0, -2.4, 1.6, -1.0])
    assert not _matches_by_hand(mutated)


def test_clipped_surrogate_keeps_the_gradient_of_the_unclipped_branch() -> None:
    """∂/∂r is Â where the unclipped term is the min, 0 where the clip binds."""
    ratio = RATIO.clone().requires_grad_(True)
    clipped_surrogate(ratio, ADV, 0.2).sum().backward()
    assert ratio.grad is not None
    assert ratio.grad.tolist() == [2.0, 0.0, -2.0, 2.0, 0.0]


def _pair() -> tuple[nn.Module, nn.Module]:
    target, source = nn.Linear(2, 1, dtype=torch.float64), nn.Linear(2, 1, dtype=torch.float64)
    with torch.no_grad():
        target.weight.copy_(torch.tensor([[1.0, -2.0]]))
        target.bias.fill_(4.0)
        source.weight.copy_(torch.tensor([[3.0, 2.0]]))
        source.bias.fill_(-1.0)
    return target, source


def test_polyak_update_moves_the_target_a_share_tau_towards_the_source() -> None:
    """τ = 0.1: ``(1-τ) θ̄ + τ θ`` = 0.9 * [1, -2, 4] + 0.1 * [3, 2, -1] = [1.2, -1.6, 3.5]."""
    target, source = _pair()
    polyak_update(target, source, 0.1)
    assert target.weight.tolist()[0] == pytest.approx([1.2, -1.6], abs=1e-12)
    assert float(target.bias) == pytest.approx(3.5, abs=1e-12)
    assert source.weight.tolist()[0] == [3.0, 2.0] and float(source.bias) == -1.0
    assert not target.weight.requires_grad or target.weight.grad is None


def test_polyak_update_check_rejects_one_minus_tau() -> None:
    """Negative control: ``τ`` and ``1-τ`` swapped moves the target 90 % of the way, which
    the hand-computed values above reject (τ = 0.1 != 1/2)."""
    target, source = _pair()
    polyak_update(target, source, 1.0 - 0.1)
    assert target.weight.tolist()[0] != pytest.approx([1.2, -1.6], abs=1e-12)
    assert target.weight.tolist()[0] == pytest.approx([2.8, 1.6], abs=1e-12)
