"""The geometric-horizon sampler of the robust actor-critic (paper Alg. 4 and 6, DESIGN.md §4).

With ``T ~ Geom(1-γ+γR)`` on {0, 1, ...}, the state ``S_T`` of a nominal trajectory is
distributed as the contaminated visitation ``d_s`` (``robust_ac.mdp.visitation``); a
trajectory that terminates before ``T`` contributes 0 (the mass ``d_s`` loses). From a
critic's ``Q`` the sampler estimates (reward form, ascent)

    g = B + κ D,   B = E[Σ_a ∇π(a|S_T) Q(S_T,a)] / c from s_0 ~ ρ,
                   D = |w| E[Σ_a ∇π(a|X_T) Q(X_T,a)] / c from x_0 ~ w / |w|,

with ``c = 1-γ+γR``, ``w`` the worst-state indicator (hard) or the soft-min weights
(smoothed, Alg. 6) of ``V(s) = Σ_a π(a|s) Q(s,a)`` and ``κ = γR |d_ρ| / (c - γR |d_w|)``
(``robust_ac.gradients.d_term_coefficient``). Without termination ``|w| = |d| = 1`` and
``κ = γR/(1-γ)``, the paper's constant; with termination the masses ``|d|`` are estimated by
the fractions of trajectories still alive at ``T``. All M trajectory pairs advance together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.gradients import d_term_coefficient
from robust_ac.policies import Policy
from robust_ac.uncertainty import check_sigma, min_weights


def action_table(policy_table: Tensor) -> Tensor:
    """Row-wise cumulative action probabilities (n, A), the last column exactly 1."""
    cum = torch.cumsum(policy_table.detach().clamp(min=0.0), dim=-1)
    return cum / cum[:, -1:]


def sample_actions(cum: Tensor, states: Tensor, generator: torch.Generator) -> Tensor:
    """``a ~ π(.|s)`` for each state, by inverse CDF on the rows of ``action_table``."""
    u = torch.rand(states.shape[0], 1, generator=generator, device=cum.device,
                   dtype=cum.dtype)
    a = torch.searchsorted(cum[states], u, right=True).squeeze(1)
    return a.clamp_(max=cum.shape[1] - 1)


def geometric_horizons(size: int, p: float, generator: torch.Generator,
                       device: torch.device | str = "cpu",
                       max_horizon: int | None = None) -> Tensor:
    """``size`` i.i.d. ``T ~ Geom(p)`` on {0, 1, ...}: ``P(T = k) = p (1-p)^k``.

    Inverse CDF: ``P(T >= k) = (1-p)^k``. ``max_horizon`` caps T (a safety net only).
    """
    if not 0.0 < p <= 1.0:
        raise ValueError(f"the geometric parameter must lie in (0, 1], got {p}")
    if p == 1.0:
        return torch.zeros(size, dtype=torch.long, device=device)
    u = torch.rand(size, generator=generator, device=device, dtype=torch.float64)
    T = torch.floor(torch.log1p(-u) / math.log1p(-p)).to(torch.long)
    return T if max_horizon is None else T.clamp_(max=max_horizon)


def rollout(simulator: BatchedSimulator, cum: Tensor, starts: Tensor, horizons: Tensor,
            generator: torch.Generator) -> tuple[Tensor, Tensor, int]:
    """Run trajectory ``i`` from ``starts[i]`` for ``horizons[i]`` nominal steps under π.

    Returns ``(S_T, alive, transitions)``: the final states, whether each trajectory is still
    alive at its T (not terminated), and the number of simulated transitions. One loop over
    time steps up to ``max T``; the live trajectories of a step advance as one batch.
    """
    state = starts.clone()
    alive = torch.ones_like(starts, dtype=torch.bool)
    transitions = 0
    t_max = int(horizons.max()) if horizons.numel() else 0
    for t in range(t_max):
        idx = torch.nonzero(alive & (horizons > t)).squeeze(1)
        if idx.numel() == 0:
            break
        s = state[idx]
        nxt, _, terminated = simulator.step(s, sample_actions(cum, s, generator))
        state[idx] = nxt
        alive[idx] = ~terminated
        transitions += idx.numel()
    return state, alive, transitions


@dataclass
class GradientSample:
    """One actor gradient estimate ``g = B + κ D`` (lists aligned with the policy parameters)."""

    grads: list[Tensor]
    B: list[Tensor]
    D: list[Tensor]  # the D term already weighted by the worst weights' mass |w|
    kappa: float
    mass_worst: float  # |w|: 1 without termination, < 1 (soft) or 0 (hard) when ⊥ is worse
    alive_rho: float  # estimate of |d_ρ| (|d_μ| for an optimisation measure μ)
    alive_worst: float  # estimate of |d_{w/|w|}| (nan without D trajectories)
    transitions: int

    @staticmethod
    def norm(grads: list[Tensor]) -> float:
        """Euclidean norm over all parameters."""
        return math.sqrt(sum(float((g * g).sum()) for g in grads))


def sample_robust_gradient(policy: Policy, Q: Tensor, simulator: BatchedSimulator,
                           gamma: float, R: float, sigma: float, pairs: int,
                           generator: torch.Generator, max_horizon: int | None = None,
                           can_terminate: bool | None = None,
                           measure: Tensor | None = None) -> GradientSample:
    """Estimate ``∇J_μ`` from ``pairs`` trajectory pairs (paper Alg. 4 lines 5-15; Alg. 6).

    ``Q`` (n, A) is the critic's table (treated as a constant). ``measure`` is the
    optimisation measure μ that ``s_0`` is drawn from (paper §3; ``None``: ``ρ``, as Alg. 4).
    Pair ``j`` shares its horizon ``T^j`` between the trajectory from ``s_0`` and the one
    from ``x_0`` (hard:
    ``argmin_s V``; smoothed: ``x_0 ~ softmin(σ, V)`` normalised, the D term multiplied by the
    weights' mass). ``g`` is the autograd of the all-actions surrogate
    ``Σ_a π(a|S_T) Q(S_T, a)`` weighted by the alive masks. With R = 0 this is the vanilla
    actor-critic gradient (no D trajectories are run).
    """
    sigma = check_sigma(sigma)
    if can_terminate is None:
        can_terminate = simulator.mdp.can_terminate
    Q = Q.detach()
    c = 1.0 - gamma + gamma * R
    with torch.no_grad():
        pi = policy.matrix().detach()
        V = (pi * Q).sum(-1)
        w = min_weights(V, sigma, can_terminate) if R > 0 else torch.zeros_like(V)
        mass = float(w.sum())
    cum = action_table(pi)
    horizons = geometric_horizons(pairs, c, generator, Q.device, max_horizon)
    if measure is None:
        starts = simulator.reset(pairs)
    else:
        starts = simulator.sample_states(measure, pairs)
    with_d = mass > 0.0
    if with_d:
        if math.isinf(sigma):
            x0 = torch.full_like(starts, int(w.argmax()))
        else:
            x0 = simulator.sample_states(w / mass, pairs)
        starts, horizons = torch.cat([starts, x0]), torch.cat([horizons, horizons])
    end, alive, transitions = rollout(simulator, cum, starts, horizons, generator)
    # ALGO LOGIC: the surrogate Σ_a π(a|S_T) Q(S_T, a) of the live trajectories
    live = alive.to(Q.dtype)
    per_traj = (policy.probs(end) * Q[end]).sum(-1) * live / (c * pairs)
    params = [p for p in policy.parameters() if p.requires_grad]
    B = list(torch.autograd.grad(per_traj[:pairs].sum(), params, retain_graph=with_d))
    alive_rho = float(live[:pairs].mean())
    if with_d:
        D = [mass * g for g in torch.autograd.grad(per_traj[pairs:].sum(), params)]
        alive_worst = float(live[pairs:].mean())
        kappa = float(d_term_coefficient(gamma, R, alive_rho, mass * alive_worst))
    else:
        D = [torch.zeros_like(p) for p in params]
        alive_worst, kappa = math.nan, 0.0
    grads = [b + kappa * d for b, d in zip(B, D, strict=True)]
    return GradientSample(grads, B, D, kappa, mass, alive_rho, alive_worst, transitions)
