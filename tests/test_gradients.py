"""The exact robust policy gradient (Thm 3.2) and smoothed gradient (Thm 5.1) vs oracles."""

from __future__ import annotations

import math

import pytest
import torch

from robust_ac import TabularMDP, robust_objective
from robust_ac.envs import make_tabular
from robust_ac.gradients import robust_gradient_table, robust_policy_gradient
from robust_ac.mdp import policy_kernel, robust_q
from robust_ac.policies import make_policy, project_simplex


def random_mdp(n: int, A: int, seed: int, terminate: bool) -> TabularMDP:
    g = torch.Generator().manual_seed(seed)
    P = torch.rand(n, A, n, generator=g, dtype=torch.float64) ** 3
    P = P / P.sum(-1, keepdim=True)
    if terminate:  # each row keeps 50-100% of its mass; the rest terminates
        P = P * (0.5 + 0.5 * torch.rand(n, A, 1, generator=g, dtype=torch.float64))
    r = torch.rand(n, A, generator=g, dtype=torch.float64) * 2 - 0.5
    rho = torch.rand(n, generator=g, dtype=torch.float64)
    return TabularMDP(P, r, 0.9, rho / rho.sum())


def interior_policy(n: int, A: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed + 100)
    return torch.softmax(torch.randn(n, A, generator=g, dtype=torch.float64), -1)


CASES = [(R, sigma, term) for R in (0.0, 0.1, 0.5) for sigma in (math.inf, 2.0, 20.0)
         for term in (False, True)]


@pytest.mark.parametrize(("R", "sigma", "terminate"), CASES)
def test_theorem_equals_autograd_of_exact_objective(R: float, sigma: float,
                                                    terminate: bool) -> None:
    for seed in range(3):
        mdp = random_mdp(7, 3, seed, terminate)
        pi = interior_policy(7, 3, seed).requires_grad_()
        (auto,) = torch.autograd.grad(robust_objective(mdp, pi, R, sigma), pi)
        table = robust_gradient_table(mdp, pi.detach(), R, sigma)
        torch.testing.assert_close(table, auto, atol=1e-8, rtol=0)


@pytest.mark.parametrize(("R", "sigma"), [(0.2, math.inf), (0.2, 5.0), (0.6, math.inf)])
@pytest.mark.parametrize("terminate", [False, True])
def test_theorem_matches_central_finite_differences(R: float, sigma: float,
                                                    terminate: bool) -> None:
    mdp = random_mdp(6, 3, 7, terminate)
    pi = interior_policy(6, 3, 7)
    table = robust_gradient_table(mdp, pi, R, sigma)
    h = 1e-6
    fd = torch.zeros_like(pi)
    for s in range(6):
        for a in range(3):
            e = torch.zeros_like(pi)
            e[s, a] = h
            fd[s, a] = (robust_objective(mdp, pi + e, R, sigma)
                        - robust_objective(mdp, pi - e, R, sigma)) / (2 * h)
    torch.testing.assert_close(table, fd, atol=1e-6, rtol=1e-6)


def test_R0_is_the_vanilla_policy_gradient_theorem() -> None:
    """R = 0: ∂J/∂π(a|s) = d^π_ρ(s) Q^π(s,a) / (1-γ) (Sutton et al. 1999)."""
    mdp = random_mdp(8, 4, 3, terminate=False)
    pi = interior_policy(8, 4, 3)
    P_pi, r_pi = policy_kernel(mdp, pi)
    eye = torch.eye(8, dtype=torch.float64)
    V = torch.linalg.solve(eye - mdp.gamma * P_pi, r_pi)
    Q = mdp.r + mdp.gamma * torch.einsum("sat,t->sa", mdp.P, V)
    d = (1 - mdp.gamma) * torch.linalg.solve((eye - mdp.gamma * P_pi).T, mdp.rho)
    expected = d[:, None] * Q / (1 - mdp.gamma)
    torch.testing.assert_close(robust_gradient_table(mdp, pi, 0.0), expected, atol=1e-10,
                               rtol=0)
    torch.testing.assert_close(robust_q(mdp, pi, 0.0), Q, atol=1e-10, rtol=0)


def test_paper_constant_without_termination() -> None:
    """Without termination the D-term is exactly γR/((1-γ)(1-γ+γR)) Σ d_{s_θ} Q (Thm 3.2)."""
    from robust_ac.mdp import robust_value, visitation

    mdp = random_mdp(6, 2, 11, terminate=False)
    pi, R, g = interior_policy(6, 2, 11), 0.3, 0.9
    V, Q = robust_value(mdp, pi, R), robust_q(mdp, pi, R)
    worst = torch.zeros(6, dtype=torch.float64)
    worst[int(V.argmin())] = 1.0
    c = 1 - g + g * R
    d_rho, d_w = visitation(mdp, pi, R, mdp.rho), visitation(mdp, pi, R, worst)
    expected = d_rho[:, None] * Q / c + g * R / ((1 - g) * c) * d_w[:, None] * Q
    torch.testing.assert_close(robust_gradient_table(mdp, pi, R), expected, atol=1e-12, rtol=0)


@pytest.mark.parametrize("kind", ["softmax", "mlp"])
@pytest.mark.parametrize("sigma", [math.inf, 3.0])
def test_parametric_policies_chain_rule_matches_autograd(kind: str, sigma: float) -> None:
    mdp = random_mdp(6, 3, 5, terminate=True)
    torch.manual_seed(0)
    policy = make_policy(kind, 6, 3, hidden=(8,))
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(torch.randn_like(p))
    grads = robust_policy_gradient(mdp, policy, 0.25, sigma)
    auto = torch.autograd.grad(robust_objective(mdp, policy.matrix(), 0.25, sigma),
                               list(policy.parameters()))
    for g, a in zip(grads, auto, strict=True):
        torch.testing.assert_close(g, a, atol=1e-8, rtol=0)


def test_simplex_projection_is_the_euclidean_projection() -> None:
    g = torch.Generator().manual_seed(0)
    x = torch.randn(50, 5, generator=g, dtype=torch.float64) * 3
    p = project_simplex(x)
    assert (p >= 0).all()
    torch.testing.assert_close(p.sum(-1), torch.ones(50, dtype=torch.float64))
    # optimality: no random point of the simplex is closer to x
    for _ in range(200):
        q = torch.distributions.Dirichlet(torch.ones(5, dtype=torch.float64)).sample((50,))
        assert ((x - p) ** 2).sum(-1).le(((x - q) ** 2).sum(-1) + 1e-12).all()
    torch.testing.assert_close(project_simplex(p), p)  # idempotent


def test_measure_replaces_rho() -> None:
    mdp = make_tabular("garnet", n_states=5, n_actions=3, reward="random", seed=2)
    pi = interior_policy(5, 3, 2).requires_grad_()
    mu = torch.tensor([0.5, 0.2, 0.1, 0.1, 0.1], dtype=torch.float64)
    (auto,) = torch.autograd.grad(robust_objective(mdp, pi, 0.2, measure=mu), pi)
    torch.testing.assert_close(robust_gradient_table(mdp, pi.detach(), 0.2, measure=mu), auto,
                               atol=1e-10, rtol=0)


def block_mdp(seed: int) -> TabularMDP:
    """Two disconnected random MDPs side by side (sizes 4 and 3), with termination."""
    a, b = random_mdp(4, 2, seed, True), random_mdp(3, 2, seed + 1, True)
    P = torch.zeros(7, 2, 7, dtype=torch.float64)
    P[:4, :, :4], P[4:, :, 4:] = a.P, b.P
    rho = torch.cat([a.rho, b.rho]) / 2
    return TabularMDP(P, torch.cat([a.r, b.r]), 0.9, rho)


def dense_copy(mdp: TabularMDP) -> TabularMDP:
    dense = TabularMDP(mdp.P, mdp.r, mdp.gamma, mdp.rho)
    object.__setattr__(dense, "_blocks", None)
    object.__setattr__(dense, "_sparse", None)
    return dense


@pytest.mark.parametrize("sigma", [math.inf, 2.0])
def test_block_diagonal_solves_equal_the_dense_solve(sigma: float) -> None:
    from robust_ac.mdp import robust_value, visitation

    mdp = block_mdp(4)
    assert mdp.blocks is not None and mdp.blocks.shape == (2, 4)
    dense = dense_copy(mdp)
    pi = interior_policy(7, 2, 4).requires_grad_()
    for R in (0.0, 0.3):
        V = robust_value(mdp, pi, R, sigma)
        torch.testing.assert_close(V, robust_value(dense, pi, R, sigma), atol=1e-12, rtol=0)
        torch.testing.assert_close(visitation(mdp, pi, R, mdp.rho),
                                   visitation(dense, pi, R, mdp.rho), atol=1e-12, rtol=0)
        (auto,) = torch.autograd.grad(mdp.rho @ V, pi)
        torch.testing.assert_close(robust_gradient_table(mdp, pi.detach(), R, sigma), auto,
                                   atol=1e-10, rtol=0)


def test_taxi_structure_blocks_and_sparse_kernel_equal_the_dense_path() -> None:
    from robust_ac.mdp import robust_q, robust_value

    taxi = make_tabular("Taxi-v4")
    assert taxi.blocks is not None and taxi.blocks.shape == (4, 125)
    assert taxi._sparse is not None
    dense = dense_copy(taxi)
    pi = interior_policy(500, 6, 0).requires_grad_()
    for sigma in (math.inf, 1.0):
        V = robust_value(taxi, pi, 0.1, sigma)
        torch.testing.assert_close(V, robust_value(dense, pi, 0.1, sigma), atol=1e-9, rtol=0)
        torch.testing.assert_close(robust_q(taxi, pi, 0.1, sigma),
                                   robust_q(dense, pi, 0.1, sigma), atol=1e-9, rtol=0)
        (auto,) = torch.autograd.grad(taxi.rho @ V, pi)
        torch.testing.assert_close(robust_gradient_table(taxi, pi.detach(), 0.1, sigma), auto,
                                   atol=1e-9, rtol=0)
