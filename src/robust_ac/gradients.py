"""The exact robust policy (sub)gradient (paper Theorem 3.2) and its smoothed form (Thm 5.1).

In reward form (docs/method.md §3), with ``d_x`` the contaminated visitation from ``x``:

    ∇J = 1/(1-γ+γR) Σ_s [d_ρ(s) + κ d_w(s)] Σ_a ∇π(a|s) Q(s,a)

where ``w`` is the worst state (hard) or the soft-min weights over states (smoothed) and
``κ = γR |d_ρ| / (1-γ+γR - γR |d_w|)`` with ``|d|`` the total mass of a visitation. Without
termination every ``|d| = 1`` and ``κ = γR/(1-γ)``, the paper's constant; with termination
``κ`` is what the chain rule through ``m = smin(V)`` gives (and ``d_w = 0`` when the terminal
outcome is the worst). Q is the robust ``Q^π`` (or ``Q_σ``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from robust_ac.mdp import TabularMDP, check_policy, evaluate_policy, visitation
from robust_ac.policies import Policy
from robust_ac.targets import d_term_coefficient, visitation_rate
from robust_ac.uncertainty import min_weights


def robust_gradient_table(mdp: TabularMDP, policy: Tensor, R: float, sigma: float = math.inf,
                          measure: Tensor | None = None) -> Tensor:
    """``∂J/∂π(a|s)`` (n, A) by Theorem 3.2 (σ = inf) or Theorem 5.1 (finite σ).

    This is the gradient for the direct parameterisation; for any other class it is chained
    through ``∂π/∂θ`` (see ``robust_policy_gradient``). ``measure`` replaces ``ρ`` by the
    optimisation measure μ (paper §3).
    """
    policy = check_policy(mdp, policy).detach()
    start = mdp.rho if measure is None else torch.as_tensor(measure, dtype=torch.float64)
    ev = evaluate_policy(mdp, policy, R, sigma)
    w = min_weights(ev.V, sigma, mdp.can_terminate)
    d = visitation(mdp, policy, R, torch.stack([start, w]), resolvent=ev.resolvent)
    d_rho, d_w, Q = d[0], d[1], ev.Q
    kappa = d_term_coefficient(mdp.gamma, R, d_rho.sum(), d_w.sum())
    c = visitation_rate(mdp.gamma, R)
    return (d_rho + kappa * d_w)[:, None] * Q / c


def robust_policy_gradient(mdp: TabularMDP, policy: Policy, R: float,
                           sigma: float = math.inf,
                           measure: Tensor | None = None) -> list[Tensor]:
    """``∇_θ J`` for the parameters of a policy module with a ``matrix()`` method.

    The theorem's table ``G = ∂J/∂π`` contracted with the policy's Jacobian:
    ``∇_θ J = Σ_{s,a} G[s,a] ∇_θ π_θ(a|s)`` (one vector-Jacobian product by autograd).
    """
    pi = policy.matrix()
    G = robust_gradient_table(mdp, pi.detach().to(torch.float64), R, sigma, measure)
    params = [p for p in policy.parameters() if p.requires_grad]
    return list(torch.autograd.grad((G.to(pi) * pi).sum(), params))
