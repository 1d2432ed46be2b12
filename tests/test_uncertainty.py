"""The R-contamination support function against brute force over nature's choices."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import torch

from robust_ac import RContamination, TabularMDP
from robust_ac.uncertainty import check_sigma, min_weights, soft_min


def _brute_force_support(P: np.ndarray, V: np.ndarray, R: float, term: bool) -> np.ndarray:
    """min over the vertices q = δ_x, x ∈ S (∪ {⊥}), of (1-R) p·V + R q·V (linear in q)."""
    outcomes = list(V) + ([0.0] if term else [])
    n, A, _ = P.shape
    out = np.empty((n, A))
    for s in range(n):
        for a in range(A):
            nominal = float(P[s, a] @ V)
            out[s, a] = min((1 - R) * nominal + R * x for x in outcomes)
    return out


@pytest.mark.parametrize("R", [0.0, 0.1, 0.5, 0.9])
@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("shift", [-3.0, 3.0])  # +3: every V > 0, so ⊥ is the worst outcome
def test_hard_support_is_nature_minimum(make_mdp: Callable[..., TabularMDP], R: float,
                                        terminate: bool, shift: float) -> None:
    mdp = make_mdp(n=6, A=3, terminate=terminate, seed=1)
    V = torch.as_tensor(np.random.default_rng(2).uniform(-1, 1, 6) + shift)
    expected = _brute_force_support(mdp.P.numpy(), V.numpy(), R, terminate)
    unc = RContamination(R)
    np.testing.assert_allclose(unc.support(mdp.P, V).numpy(), expected, atol=1e-12, rtol=0)
    # explicit flag and auto-detection agree
    np.testing.assert_allclose(unc.support(mdp.P, V, can_terminate=terminate).numpy(),
                               expected, atol=1e-12, rtol=0)
    worst = unc.worst_value(V, can_terminate=terminate)
    assert float(worst) == (min(float(V.min()), 0.0) if terminate else float(V.min()))
    state = unc.worst_state(V, can_terminate=terminate)
    if terminate and shift > 0:
        assert state is None
        assert (min_weights(V, math.inf, can_terminate=True) == 0).all()
    else:
        assert state == int(np.argmin(V.numpy()))
        w = min_weights(V, math.inf, can_terminate=terminate)
        assert w.sum() == 1 and w[state] == 1


@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("sigma", [0.1, 1.0, 30.0])
def test_soft_min_and_weights(terminate: bool, sigma: float) -> None:
    V = torch.as_tensor(np.random.default_rng(3).uniform(-2, 2, (4, 7)))  # batched, last dim
    vals = np.concatenate([V.numpy(), np.zeros((4, 1))], 1) if terminate else V.numpy()
    ref = -np.log(np.exp(-sigma * vals).sum(-1)) / sigma
    np.testing.assert_allclose(soft_min(V, sigma, terminate).numpy(), ref, atol=1e-12, rtol=0)
    n_out = vals.shape[1]
    hard = vals.min(-1)
    assert (ref <= hard + 1e-12).all() and (ref >= hard - math.log(n_out) / sigma - 1e-12).all()
    # the weights are the gradient of the soft-min (terminal weight dropped)
    Vg = V.clone().requires_grad_(True)
    soft_min(Vg, sigma, terminate).sum().backward()
    w = min_weights(V, sigma, terminate)
    np.testing.assert_allclose(w.numpy(), Vg.grad.numpy(), atol=1e-12, rtol=0)
    e = np.exp(-sigma * (vals - vals.min(-1, keepdims=True)))
    np.testing.assert_allclose(w.numpy(), (e / e.sum(-1, keepdims=True))[:, :7], atol=1e-12)
    terminal_weight = (e[:, 7] / e.sum(-1)) if terminate else 0.0
    np.testing.assert_allclose(w.sum(-1).numpy(), 1.0 - terminal_weight, atol=1e-12, rtol=0)


def test_soft_min_is_stable_and_tends_to_min() -> None:
    V = torch.tensor([1e4, 1e4 + 1.0, 2e4], dtype=torch.float64)
    for sigma in (1.0, 1e3, 1e8):
        m = soft_min(V, sigma)
        assert torch.isfinite(m) and 1e4 - math.log(3) / sigma - 1e-9 <= float(m) <= 1e4
        assert torch.isfinite(min_weights(V, sigma)).all()
    assert float(soft_min(V, math.inf)) == 1e4
    # with termination the terminal 0 dominates positive values
    assert float(soft_min(V, 1e3, can_terminate=True)) == pytest.approx(0.0, abs=1e-9)


def test_smoothed_support_formula(make_mdp: Callable[..., TabularMDP]) -> None:
    mdp = make_mdp(n=5, A=2, terminate=True, seed=4)
    V = torch.as_tensor(np.random.default_rng(5).uniform(-1, 1, 5))
    R, sigma = 0.3, 2.0
    vals = np.append(V.numpy(), 0.0)
    smin = -np.log(np.exp(-sigma * vals).sum()) / sigma
    ref = (1 - R) * mdp.P.numpy() @ V.numpy() + R * smin
    np.testing.assert_allclose(RContamination(R).support(mdp.P, V, sigma).numpy(), ref,
                               atol=1e-12, rtol=0)


@pytest.mark.parametrize("R", [-0.1, 1.0, 2.0, math.nan])
def test_R_outside_unit_interval_is_rejected(R: float) -> None:
    with pytest.raises(ValueError, match="R must lie"):
        RContamination(R)


@pytest.mark.parametrize("sigma", [0.0, -1.0, -math.inf, math.nan])
def test_bad_sigma_is_rejected(sigma: float) -> None:
    with pytest.raises(ValueError, match="sigma"):
        check_sigma(sigma)
    with pytest.raises(ValueError, match="sigma"):
        soft_min(torch.zeros(3), sigma)
    with pytest.raises(ValueError, match="sigma"):
        RContamination(0.1).support(torch.full((2, 1, 2), 0.5), torch.zeros(2), sigma)
