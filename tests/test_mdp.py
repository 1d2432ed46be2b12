"""Exact robust evaluation (docs/method.md §2) against independent numpy Bellman iterations."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
import torch

import robust_ac
from robust_ac import TabularMDP, robust_q, robust_value, robust_value_iteration, visitation
from robust_ac.mdp import robust_objective, robust_policy_evaluation_iterative

INF = math.inf


# ---------------------------------------------------------------- independent references
def _np(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray, float, bool]:
    P, r = mdp.P.numpy(), mdp.r.numpy()
    return P, r, mdp.gamma, bool((P.sum(-1) < 1 - 1e-12).any())


def np_smin(V: np.ndarray, sigma: float, term: bool) -> float:
    """min (or stable soft-min) over the states and, with termination, the terminal 0."""
    vals = np.append(V, 0.0) if term else V
    lo = vals.min()
    if math.isinf(sigma):
        return float(lo)
    return float(lo - np.log(np.exp(-sigma * (vals - lo)).sum()) / sigma)


def bellman_eval(mdp: TabularMDP, pi: np.ndarray, R: float, sigma: float = INF,
                 tol: float = 1e-14) -> np.ndarray:
    """``V = Σ_a π [r + γ((1-R) P V + R smin V)]`` by plain fixed-point iteration."""
    P, r, g, term = _np(mdp)
    V = np.zeros(len(r))
    for _ in range(100_000):
        Q = r + g * ((1 - R) * P @ V + R * np_smin(V, sigma, term))
        V_new = (pi * Q).sum(-1)
        if np.abs(V_new - V).max() < tol:
            return V_new
        V = V_new
    raise AssertionError("reference Bellman iteration did not converge")


def bellman_cost_eval(mdp_c: tuple[np.ndarray, np.ndarray, float, bool], pi: np.ndarray,
                      R: float, tol: float = 1e-14) -> np.ndarray:
    """The paper's cost form: nature MAXIMISES, ``(1-R) p·V + R max(V ∪ {0 if ⊥})``."""
    P, c, g, term = mdp_c
    V = np.zeros(len(c))
    for _ in range(100_000):
        worst = max(V.max(), 0.0) if term else V.max()
        V_new = (pi * (c + g * ((1 - R) * P @ V + R * worst))).sum(-1)
        if np.abs(V_new - V).max() < tol:
            return V_new
        V = V_new
    raise AssertionError("reference cost iteration did not converge")


def bellman_optimal(mdp: TabularMDP, R: float, sigma: float = INF,
                    tol: float = 1e-14) -> np.ndarray:
    """Robust value iteration ``V = max_a [r + γ((1-R) P V + R smin V)]``."""
    P, r, g, term = _np(mdp)
    V = np.zeros(len(r))
    for _ in range(100_000):
        V_new = (r + g * ((1 - R) * P @ V + R * np_smin(V, sigma, term))).max(-1)
        if np.abs(V_new - V).max() < tol:
            return V_new
        V = V_new
    raise AssertionError("reference value iteration did not converge")


# ---------------------------------------------------------------- closed form vs iteration
@pytest.mark.parametrize("R", [0.0, 0.1, 0.5, 0.9])
@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("reward_low", [-1.0, 0.2])  # 0.2: V > 0, so ⊥ is nature's choice
@pytest.mark.parametrize("seed", [0, 1])
def test_closed_form_equals_bellman_iteration(make_mdp: Callable[..., TabularMDP],
                                              make_policy: Callable[..., torch.Tensor],
                                              R: float, terminate: bool, reward_low: float,
                                              seed: int) -> None:
    mdp = make_mdp(n=7, A=3, gamma=0.9, terminate=terminate, seed=seed, reward_low=reward_low)
    assert mdp.can_terminate == terminate
    pi = make_policy(7, 3, seed)
    V_ref = bellman_eval(mdp, pi.numpy(), R)
    V = robust_value(mdp, pi, R)
    np.testing.assert_allclose(V.numpy(), V_ref, atol=1e-9, rtol=0)
    # Q is consistent with V: Q = r + γ((1-R) P V + R min V), V = Σ π Q
    P, r, g, term = _np(mdp)
    Q_ref = r + g * ((1 - R) * P @ V_ref + R * np_smin(V_ref, INF, term))
    Q = robust_q(mdp, pi, R)
    np.testing.assert_allclose(Q.numpy(), Q_ref, atol=1e-9, rtol=0)
    np.testing.assert_allclose((pi * Q).sum(-1).numpy(), V_ref, atol=1e-9, rtol=0)
    J = robust_objective(mdp, pi, R)
    assert abs(float(J) - float(mdp.rho.numpy() @ V_ref)) < 1e-9


@pytest.mark.parametrize("R", [0.1, 0.5, 0.9])
@pytest.mark.parametrize("sigma", [0.5, 5.0, 50.0])
@pytest.mark.parametrize("terminate", [False, True])
def test_smoothed_value_equals_smoothed_bellman_iteration(
        make_mdp: Callable[..., TabularMDP], make_policy: Callable[..., torch.Tensor],
        R: float, sigma: float, terminate: bool) -> None:
    mdp = make_mdp(n=6, A=3, gamma=0.9, terminate=terminate, seed=3)
    pi = make_policy(6, 3, 3)
    V_ref = bellman_eval(mdp, pi.numpy(), R, sigma)
    np.testing.assert_allclose(robust_value(mdp, pi, R, sigma).numpy(), V_ref, atol=1e-9, rtol=0)
    P, r, g, term = _np(mdp)
    Q_ref = r + g * ((1 - R) * P @ V_ref + R * np_smin(V_ref, sigma, term))
    np.testing.assert_allclose(robust_q(mdp, pi, R, sigma).numpy(), Q_ref, atol=1e-9, rtol=0)


@pytest.mark.parametrize("terminate", [False, True])
def test_iterative_reference_matches(make_mdp: Callable[..., TabularMDP],
                                     make_policy: Callable[..., torch.Tensor],
                                     terminate: bool) -> None:
    mdp = make_mdp(n=5, A=2, terminate=terminate, seed=4)
    pi = make_policy(5, 2, 4)
    for sigma in (INF, 3.0):
        V = robust_policy_evaluation_iterative(mdp, pi, 0.3, sigma, tol=1e-12)
        np.testing.assert_allclose(V.numpy(), bellman_eval(mdp, pi.numpy(), 0.3, sigma),
                                   atol=1e-9, rtol=0)


@pytest.mark.parametrize("terminate", [False, True])
def test_R_zero_is_nominal_evaluation(make_mdp: Callable[..., TabularMDP],
                                      make_policy: Callable[..., torch.Tensor],
                                      terminate: bool) -> None:
    mdp = make_mdp(n=8, A=4, gamma=0.95, terminate=terminate, seed=5)
    pi = make_policy(8, 4, 5).numpy()
    P, r, g, _ = _np(mdp)
    P_pi = np.einsum("sa,sat->st", pi, P)
    V_nom = np.linalg.solve(np.eye(8) - g * P_pi, (pi * r).sum(-1))
    np.testing.assert_allclose(robust_value(mdp, torch.as_tensor(pi), 0.0).numpy(), V_nom,
                               atol=1e-10, rtol=0)
    # and robustness costs value: V^R <= V^0 for R > 0
    assert (robust_value(mdp, torch.as_tensor(pi), 0.3).numpy() <= V_nom + 1e-12).all()


@pytest.mark.parametrize("R", [0.0, 0.1, 0.5, 0.9])
@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("reward_low", [-1.0, 0.2])
def test_cost_reward_duality(make_mdp: Callable[..., TabularMDP],
                             make_policy: Callable[..., torch.Tensor], R: float,
                             terminate: bool, reward_low: float) -> None:
    """docs/method.md §1: for c = -r, the paper's robust cost value is minus our robust value."""
    mdp = make_mdp(n=6, A=3, terminate=terminate, seed=6, reward_low=reward_low)
    pi = make_policy(6, 3, 6)
    P, r, g, term = _np(mdp)
    V_cost = bellman_cost_eval((P, -r, g, term), pi.numpy(), R)
    np.testing.assert_allclose(robust_value(mdp, pi, R).numpy(), -V_cost, atol=1e-9, rtol=0)


@pytest.mark.parametrize("terminate", [False, True])
def test_soft_value_tends_to_hard_within_bound(make_mdp: Callable[..., TabularMDP],
                                               make_policy: Callable[..., torch.Tensor],
                                               terminate: bool) -> None:
    n, R = 9, 0.4
    mdp = make_mdp(n=n, A=3, gamma=0.9, terminate=terminate, seed=7)
    pi = make_policy(n, 3, 7)
    V = robust_value(mdp, pi, R).numpy()
    n_outcomes = n + 1 if terminate else n
    gaps = []
    for sigma in (1.0, 10.0, 100.0, 1e3, 1e4, 1e5):
        V_s = robust_value(mdp, pi, R, sigma).numpy()
        bound = mdp.gamma * R * math.log(n_outcomes) / ((1 - mdp.gamma) * sigma)
        gap = V - V_s
        assert (gap >= -1e-10).all(), "smin <= min, so V_sigma <= V"
        assert gap.max() <= bound + 1e-10, (sigma, gap.max(), bound)
        gaps.append(gap.max())
    assert gaps[0] > 1e-3 and gaps[-1] < 1e-4  # the bound is not vacuous here
    assert all(a >= b for a, b in itertools.pairwise(gaps))


# ---------------------------------------------------------------- robust optimum
@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("R", [0.0, 0.2, 0.7])
def test_robust_value_iteration(make_mdp: Callable[..., TabularMDP], terminate: bool,
                                R: float) -> None:
    n, A = 6, 3
    mdp = make_mdp(n=n, A=A, gamma=0.9, terminate=terminate, seed=8)
    V_star, pi_star = robust_value_iteration(mdp, R)
    np.testing.assert_allclose(V_star.numpy(), bellman_optimal(mdp, R), atol=1e-9, rtol=0)
    assert ((pi_star == 0) | (pi_star == 1)).all() and (pi_star.sum(-1) == 1).all()
    np.testing.assert_allclose(robust_value(mdp, pi_star, R).numpy(), V_star.numpy(),
                               atol=1e-9, rtol=0)
    np.testing.assert_allclose(bellman_eval(mdp, pi_star.numpy(), R), V_star.numpy(),
                               atol=1e-9, rtol=0)
    rng = np.random.default_rng(0)
    eye = torch.eye(A, dtype=torch.float64)
    for _ in range(1000):
        pi = eye[torch.as_tensor(rng.integers(A, size=n))]
        assert (robust_value(mdp, pi, R) <= V_star + 1e-9).all()


def test_smoothed_value_iteration(make_mdp: Callable[..., TabularMDP]) -> None:
    mdp = make_mdp(n=6, A=3, terminate=True, seed=9)
    V_star, pi_star = robust_value_iteration(mdp, 0.3, sigma=2.0)
    np.testing.assert_allclose(V_star.numpy(), bellman_optimal(mdp, 0.3, 2.0), atol=1e-9, rtol=0)
    np.testing.assert_allclose(robust_value(mdp, pi_star, 0.3, 2.0).numpy(), V_star.numpy(),
                               atol=1e-9, rtol=0)


# ---------------------------------------------------------------- autograd
def _fd_jacobian(mdp: TabularMDP, pi: np.ndarray, R: float, sigma: float,
                 eps: float = 1e-5) -> np.ndarray:
    """Central differences of the INDEPENDENT Bellman fixed point, (n, n, A)."""
    n, A = pi.shape
    jac = np.zeros((n, n, A))
    for s in range(n):
        for a in range(A):
            d = np.zeros_like(pi)
            d[s, a] = eps
            jac[:, s, a] = (bellman_eval(mdp, pi + d, R, sigma)
                            - bellman_eval(mdp, pi - d, R, sigma)) / (2 * eps)
    return jac


@pytest.mark.parametrize("sigma", [INF, 4.0])
@pytest.mark.parametrize(("terminate", "reward_low"), [(False, -1.0), (True, -1.0),
                                                       (True, 0.2)])
def test_autograd_matches_finite_differences(make_mdp: Callable[..., TabularMDP],
                                             make_policy: Callable[..., torch.Tensor],
                                             sigma: float, terminate: bool,
                                             reward_low: float) -> None:
    n, A, R = 5, 3, 0.3
    mdp = make_mdp(n=n, A=A, terminate=terminate, seed=10, reward_low=reward_low)
    pi = make_policy(n, A, 10)
    V = robust_value(mdp, pi, R).numpy()
    if math.isinf(sigma):  # a differentiable point: a unique worst outcome
        vals = np.sort(np.append(V, 0.0) if terminate else V)
        assert vals[1] - vals[0] > 1e-3
    jac = torch.autograd.functional.jacobian(lambda p: robust_value(mdp, p, R, sigma), pi)
    np.testing.assert_allclose(jac.numpy(), _fd_jacobian(mdp, pi.numpy(), R, sigma),
                               atol=1e-6, rtol=0)


# ---------------------------------------------------------------- visitation
@pytest.mark.parametrize("terminate", [False, True])
def test_visitation_is_the_discounted_series(make_mdp: Callable[..., TabularMDP],
                                             make_policy: Callable[..., torch.Tensor],
                                             terminate: bool) -> None:
    n, R = 5, 0.25
    mdp = make_mdp(n=n, A=2, terminate=terminate, seed=11)
    pi = make_policy(n, 2, 11).numpy()
    P_pi = np.einsum("sa,sat->st", pi, mdp.P.numpy())
    g = mdp.gamma * (1 - R)
    series, term = np.zeros((n, n)), np.eye(n)
    for _ in range(2000):  # Σ_t g^t P_π^t, row s = start state s
        series += term
        term = g * term @ P_pi
    d_ref = (1 - mdp.gamma + mdp.gamma * R) * series
    d = visitation(mdp, torch.as_tensor(pi), R, torch.eye(n, dtype=torch.float64))
    np.testing.assert_allclose(d.numpy(), d_ref, atol=1e-12, rtol=0)
    d_rho = visitation(mdp, torch.as_tensor(pi), R, mdp.rho)
    np.testing.assert_allclose(d_rho.numpy(), mdp.rho.numpy() @ d_ref, atol=1e-12, rtol=0)
    sums = d.sum(-1).numpy()
    assert (np.abs(sums - 1) < 1e-12).all() if not terminate else (sums < 1).any()


# ---------------------------------------------------------------- validation
def _valid() -> dict[str, np.ndarray | float]:
    P = np.full((3, 2, 3), 1 / 3)
    return {"P": P, "r": np.zeros((3, 2)), "gamma": 0.9, "rho": np.full(3, 1 / 3)}


@pytest.mark.parametrize(("change", "match"), [
    ({"P": -np.full((3, 2, 3), 1 / 3)}, "negative"),
    ({"P": np.full((3, 2, 3), 0.5)}, "at most 1"),
    ({"P": np.full((3, 2, 4), 0.25)}, "shape"),
    ({"P": np.full((3, 3), 1 / 3)}, "shape"),
    ({"P": np.full((0, 2, 0), 0.0), "r": np.zeros((0, 2)), "rho": np.zeros(0)}, "at least"),
    ({"P": np.full((3, 2, 3), np.nan)}, "finite"),
    ({"r": np.zeros((3, 3))}, "r must have shape"),
    ({"rho": np.full(4, 0.25)}, "rho must have shape"),
    ({"rho": np.array([0.5, 0.6, -0.1])}, "probability distribution"),
    ({"rho": np.array([0.5, 0.4, 0.0])}, "probability distribution"),
    ({"gamma": 1.0}, "gamma"),
    ({"gamma": -0.1}, "gamma"),
])
def test_tabular_mdp_rejects(change: dict[str, np.ndarray | float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TabularMDP(**(_valid() | change))  # type: ignore[arg-type]


def test_evaluation_rejects_bad_arguments() -> None:
    mdp = TabularMDP(**_valid())  # type: ignore[arg-type]
    pi = torch.full((3, 2), 0.5, dtype=torch.float64)
    for R in (-0.1, 1.0, 1.5):
        with pytest.raises(ValueError, match="R must lie"):
            robust_value(mdp, pi, R)
    for sigma in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="sigma"):
            robust_value(mdp, pi, 0.1, sigma)
    with pytest.raises(ValueError, match="policy must have shape"):
        robust_value(mdp, torch.full((3, 3), 1 / 3), 0.1)
    with pytest.raises(ValueError, match="R must lie"):
        robust_ac.robust_value_iteration(mdp, 1.0)
