"""Tabular MDPs and their exact robust evaluation under R-contamination (docs/method.md §1-2).

Everything here is float64 and exact: the robust value of a policy is two linear solves
(closed form for the hard min, a scalar Newton solve for the soft-min), robust value
iteration gives ``J*``. These are the oracles every estimator in the project is tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

from robust_ac.uncertainty import RContamination, check_sigma, min_weights, soft_min

_TOL = 1e-9


def _as_tensor(x: Tensor | np.ndarray, name: str) -> Tensor:
    t = torch.as_tensor(np.asarray(x) if not isinstance(x, Tensor) else x)
    if not torch.is_floating_point(t) and t.dtype != torch.bool:
        t = t.to(torch.float64)
    t = t.to(torch.float64)
    if not torch.isfinite(t).all():
        raise ValueError(f"{name} must be finite")
    return t


@dataclass(frozen=True, eq=False)
class TabularMDP:
    """A finite MDP ``(P, r, gamma, rho)`` with optional termination.

    ``P[s, a, s']`` (n, A, n) is the nominal kernel; a row may sum to less than 1, the missing
    mass being the probability of terminating (the terminal outcome has value 0 and no
    actions). ``r`` (n, A) is the expected reward, ``rho`` (n,) the initial distribution.
    """

    P: Tensor  # numpy arrays are accepted too (converted to float64 tensors)
    r: Tensor
    gamma: float
    rho: Tensor
    _can_terminate: bool = field(init=False, repr=False)
    _blocks: Tensor | None = field(init=False, repr=False)
    _sparse: tuple[Tensor, Tensor, Tensor] | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        P = _as_tensor(self.P, "P")
        r = _as_tensor(self.r, "r")
        rho = _as_tensor(self.rho, "rho")
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(f"P must have shape (n, A, n), got {tuple(P.shape)}")
        n, A, _ = P.shape
        if n == 0 or A == 0:
            raise ValueError("P must have at least one state and one action")
        if r.shape != (n, A):
            raise ValueError(f"r must have shape (n, A) = {(n, A)}, got {tuple(r.shape)}")
        if rho.shape != (n,):
            raise ValueError(f"rho must have shape (n,) = {(n,)}, got {tuple(rho.shape)}")
        if (P < 0).any():
            raise ValueError("P has negative probabilities")
        row_sums = P.sum(-1)
        if (row_sums > 1 + _TOL).any():
            s, a = np.unravel_index(int(row_sums.argmax()), (n, A))
            raise ValueError(f"P rows must sum to at most 1; P[{s}, {a}] sums to "
                             f"{float(row_sums.max()):.12g}")
        if (rho < 0).any() or abs(float(rho.sum()) - 1.0) > 1e-8:
            raise ValueError(f"rho must be a probability distribution (>= 0, sums to 1), "
                             f"sums to {float(rho.sum()):.12g}")
        gamma = float(self.gamma)
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must lie in [0, 1), got {gamma}")
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "rho", rho)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "_can_terminate", bool((row_sums < 1.0 - 1e-12).any()))
        object.__setattr__(self, "_blocks", _independent_blocks(P))
        flat = P.reshape(n * A, n)
        sparse = int(torch.count_nonzero(flat)) <= 0.1 * n * A * n
        nz = flat.nonzero() if sparse else None  # the kernel's non-zeros, where that is cheaper
        object.__setattr__(self, "_sparse", None if nz is None else (
            nz[:, 0], nz[:, 1], flat[nz[:, 0], nz[:, 1]]))

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    @property
    def can_terminate(self) -> bool:
        """Whether some transition leads to the terminal outcome with positive probability."""
        return self._can_terminate

    @property
    def blocks(self) -> Tensor | None:
        """State indices (k, L) of the kernel's independent components, padded with ``n``, or
        ``None`` when it does not decompose usefully (see ``_independent_blocks``)."""
        return self._blocks

    def to_numpy(self) -> dict[str, np.ndarray]:
        """The arrays of the model, as saved to ``mdp.npz``."""
        return {"P": self.P.numpy(), "r": self.r.numpy(), "gamma": np.array(self.gamma),
                "rho": self.rho.numpy()}


def _independent_blocks(P: Tensor, max_fraction: float = 0.75) -> Tensor | None:
    """Connected components of the kernel's support graph (any action, either direction).

    Without an edge between two components, ``I - γ(1-R) P_π`` is block diagonal for every
    policy; nature's min couples them only through the scalar ``m``. Taxi splits into 4 of
    125 states (one per destination). Returns the (k, L) index table padded with ``n`` when
    there are several components and the largest has at most ``max_fraction`` of the states.
    """
    n = P.shape[0]
    support = (P > 0).any(1).numpy()
    linked = support | support.T
    if _connected(linked):  # one component (every dense kernel): nothing to split
        return None
    src, dst = np.nonzero(linked)
    labels = np.arange(n)
    while True:  # label propagation: every state takes the smallest label of its component
        new = labels.copy()
        np.minimum.at(new, src, labels[dst])
        new = new[new]
        if np.array_equal(new, labels):
            break
        labels = new
    comps = [np.flatnonzero(labels == c) for c in np.unique(labels)]
    L = max(len(c) for c in comps)
    if len(comps) == 1 or L > max_fraction * n:
        return None
    table = np.full((len(comps), L), n)
    for i, c in enumerate(comps):
        table[i, : len(c)] = c
    return torch.as_tensor(table, dtype=torch.long)


def _connected(linked: np.ndarray) -> bool:
    """Whether the undirected graph with the (n, n) adjacency ``linked`` is connected: a
    breadth-first search from state 0, one boolean frontier at a time (``n²`` work in all)."""
    seen = np.zeros(linked.shape[0], dtype=bool)
    seen[0] = True
    frontier = seen.copy()
    while frontier.any():
        frontier = linked[frontier].any(0) & ~seen
        seen |= frontier
    return bool(seen.all())


def check_policy(mdp: TabularMDP, policy: Tensor) -> Tensor:
    """Return ``policy`` as float64 (n, A) after checking its shape."""
    policy = torch.as_tensor(policy)
    if policy.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"policy must have shape {(mdp.n_states, mdp.n_actions)}, "
                         f"got {tuple(policy.shape)}")
    return policy.to(torch.float64)


def policy_kernel(mdp: TabularMDP, policy: Tensor) -> tuple[Tensor, Tensor]:
    """``(P_π, r_π)``: ``P_π[s, s'] = Σ_a π(a|s) P[s, a, s']`` and ``r_π[s] = Σ_a π(a|s) r``."""
    r_pi = (policy * mdp.r).sum(-1)
    if mdp._sparse is None:
        return torch.einsum("sa,sat->st", policy, mdp.P), r_pi
    row, col, val = mdp._sparse
    n = mdp.n_states
    flat = (row // mdp.n_actions) * n + col
    weights = policy.reshape(-1)[row] * val
    P_pi = torch.zeros(n * n, dtype=weights.dtype).index_add(0, flat, weights)
    return P_pi.reshape(n, n), r_pi


def expected_next_value(mdp: TabularMDP, V: Tensor) -> Tensor:
    """``Σ_s' P[s, a, s'] V(s')`` (n, A) (the terminal outcome contributes 0)."""
    if mdp._sparse is None:
        return torch.einsum("sat,t->sa", mdp.P, V)
    row, col, val = mdp._sparse
    out = V.new_zeros(mdp.n_states * mdp.n_actions).index_add(0, row, val * V[col])
    return out.reshape(mdp.n_states, mdp.n_actions)


class Resolvent:
    """LU factors of ``M = I - γ(1-R) P_π``, one per independent block where P decomposes.

    ``solve(rhs)`` gives ``M^{-1} rhs`` and ``solve(rhs, adjoint=True)`` gives ``M^{-T} rhs``
    for rhs of shape (n, j); both are differentiable (autograd through the LU).
    """

    def __init__(self, mdp: TabularMDP, P_pi: Tensor, R: float) -> None:
        n, c = mdp.n_states, mdp.gamma * (1.0 - R)
        self.n, self.blocks = n, mdp.blocks
        if self.blocks is None:
            M = torch.eye(n, dtype=P_pi.dtype, device=P_pi.device) - c * P_pi
        else:  # padding index n is a zero row/column of P_π, so its block rows are I
            idx = self.blocks.to(P_pi.device)
            padded = nn.functional.pad(P_pi, (0, 1, 0, 1))
            L = idx.shape[1]
            M = (torch.eye(L, dtype=P_pi.dtype, device=P_pi.device)
                 - c * padded[idx[:, :, None], idx[:, None, :]])
        self.lu, self.pivots = torch.linalg.lu_factor(M)

    def solve(self, rhs: Tensor, adjoint: bool = False) -> Tensor:
        if self.blocks is None:
            return torch.linalg.lu_solve(self.lu, self.pivots, rhs, adjoint=adjoint)
        idx = self.blocks.to(rhs.device)
        padded = nn.functional.pad(rhs, (0, 0, 0, 1))
        x = torch.linalg.lu_solve(self.lu, self.pivots, padded[idx], adjoint=adjoint)
        out = rhs.new_zeros(self.n + 1, rhs.shape[1])
        return out.index_copy(0, idx.reshape(-1), x.reshape(-1, rhs.shape[1]))[: self.n]


def contaminated_resolvent(mdp: TabularMDP, policy: Tensor, R: float) -> Resolvent:
    """The factorised ``I - γ(1-R) P_π``, shared by the value and visitation solves."""
    return Resolvent(mdp, policy_kernel(mdp, policy)[0], R)


def _affine_parts(mdp: TabularMDP, policy: Tensor, R: float,
                  resolvent: Resolvent) -> tuple[Tensor, Tensor]:
    """``(a, b)`` with ``V = a + b · m`` for any worst value ``m`` (docs/method.md §2)."""
    r_pi = (policy * mdp.r).sum(-1)
    # γR Σ_a π(a|s) (= γR on the simplex) keeps V = T_π V exact off the simplex too, so that
    # autograd in any direction of π matches the policy gradient theorem.
    rhs = torch.stack([r_pi, mdp.gamma * R * policy.sum(-1)], dim=-1)
    sol = resolvent.solve(rhs)
    return sol[:, 0], sol[:, 1]


def _soft_worst_value(a: Tensor, b: Tensor, sigma: float, can_terminate: bool,
                      tol: float = 1e-13, max_iter: int = 100) -> Tensor:
    """Solve ``m = smin_σ(a + b m)`` by Newton's method, differentiable by implicit function.

    ``f(m) = smin(a + b m) - m`` is concave and strictly decreasing (every ``b_s < 1``), so
    Newton converges monotonically. The returned ``m`` carries the implicit gradient
    ``∂smin/∂θ / (1 - w·b)`` with ``w`` the soft-min weights.
    """
    with torch.no_grad():
        ad, bd = a.detach(), b.detach()
        m = soft_min(ad, math.inf, can_terminate)  # any start: after one step Newton is monotone
        for _ in range(max_iter):
            V = ad + bd * m
            w = min_weights(V, sigma, can_terminate)
            step = (soft_min(V, sigma, can_terminate) - m) / (1.0 - (w * bd).sum())
            m = m + step
            if abs(float(step)) <= tol * max(1.0, abs(float(m))):
                break
        w = min_weights(ad + bd * m, sigma, can_terminate)
        denom = 1.0 - (w * bd).sum()
    # One implicit-function step: value m (to tolerance), gradient dm/dθ of the fixed point.
    return m + (soft_min(a + b * m, sigma, can_terminate) - m) / denom


@dataclass(frozen=True)
class PolicyEvaluation:
    """The exact robust evaluation of one policy: ``V`` (n,), ``Q`` (n, A), nature's worst
    value ``m`` (scalar) and the factorised ``I - γ(1-R) P_π`` (for visitation solves)."""

    V: Tensor
    Q: Tensor
    m: Tensor
    resolvent: Resolvent


def evaluate_policy(mdp: TabularMDP, policy: Tensor, R: float,
                    sigma: float = math.inf) -> PolicyEvaluation:
    """``V^π``, ``Q^π`` and ``m`` from one LU factorisation (see ``robust_value``)."""
    policy = check_policy(mdp, policy)
    R = RContamination(R).R
    sigma = check_sigma(sigma)
    resolvent = contaminated_resolvent(mdp, policy, R)
    a, b = _affine_parts(mdp, policy, R, resolvent)
    term = mdp.can_terminate
    if math.isinf(sigma):
        m = (a / (1.0 - b)).min()
        if term:
            m = torch.clamp(m, max=0.0)
    else:
        m = _soft_worst_value(a, b, sigma, term)
    V = a + b * m
    Q = mdp.r + mdp.gamma * ((1.0 - R) * expected_next_value(mdp, V) + R * m)
    return PolicyEvaluation(V, Q, m, resolvent)


def robust_value(mdp: TabularMDP, policy: Tensor, R: float, sigma: float = math.inf) -> Tensor:
    """Exact robust value ``V^π`` (n,) under R-contamination (smoothed ``V_σ`` for finite σ).

    Hard min: the closed form ``V = a + b m``, ``m = min(0, min_s a_s / (1 - b_s))`` (docs/method.md
    §2), differentiable in ``policy``. Soft-min: the fixed point of the smoothed Bellman
    operator (paper §5), solved to ~1e-13 and differentiable by the implicit function theorem.
    """
    return evaluate_policy(mdp, policy, R, sigma).V


def robust_q(mdp: TabularMDP, policy: Tensor, R: float, sigma: float = math.inf) -> Tensor:
    """Robust action value ``Q^π(s,a) = r(s,a) + γ σ_{s,a}(V^π)`` (n, A) (``Q_σ`` for finite σ)."""
    return evaluate_policy(mdp, policy, R, sigma).Q


def robust_objective(mdp: TabularMDP, policy: Tensor, R: float, sigma: float = math.inf,
                     measure: Tensor | None = None) -> Tensor:
    """``J(π) = Σ_s ρ(s) V^π(s)`` (``measure`` replaces ``ρ``, e.g. the optimisation measure μ)."""
    weights = mdp.rho if measure is None else torch.as_tensor(measure, dtype=torch.float64)
    return weights @ robust_value(mdp, policy, R, sigma)


def robust_bellman(mdp: TabularMDP, policy: Tensor, V: Tensor, R: float,
                   sigma: float = math.inf) -> Tensor:
    """One application of the robust Bellman operator ``T_π V`` (docs/method.md §1)."""
    support = RContamination(R).support(mdp.P, V, sigma, mdp.can_terminate)
    return (policy * (mdp.r + mdp.gamma * support)).sum(-1)


def robust_policy_evaluation_iterative(mdp: TabularMDP, policy: Tensor, R: float,
                                       sigma: float = math.inf, tol: float = 1e-10,
                                       max_iter: int = 1_000_000) -> Tensor:
    """``V^π`` by iterating ``T_π`` from 0 until the sup-norm step is below ``tol``.

    The slow, obviously-correct reference that the closed form is tested and benchmarked
    against.
    """
    policy = check_policy(mdp, policy)
    V = torch.zeros(mdp.n_states, dtype=torch.float64)
    for _ in range(max_iter):
        V_new = robust_bellman(mdp, policy, V, R, sigma)
        if float((V_new - V).abs().max()) <= tol * (1.0 - mdp.gamma):
            return V_new
        V = V_new
    raise RuntimeError(f"robust policy evaluation did not converge in {max_iter} iterations")


def robust_value_iteration(mdp: TabularMDP, R: float, sigma: float = math.inf,
                           tol: float = 1e-10,
                           max_iter: int = 10_000) -> tuple[Tensor, Tensor]:
    """Robust optimal value ``V*`` and a deterministic optimal policy (one-hot, (n, A)).

    Robust policy iteration: exact evaluation (closed form) and greedy improvement w.r.t.
    the robust Q; it stops when the greedy policy is stable, then confirms with a
    Bellman-optimality residual ``max_a [r + γσ(V)] - V`` below ``tol``.
    """
    n, A = mdp.n_states, mdp.n_actions
    unc = RContamination(R)
    actions = torch.zeros(n, dtype=torch.long)
    eye = torch.eye(A, dtype=torch.float64)
    for _ in range(max_iter):
        policy = eye[actions]
        V = robust_value(mdp, policy, R, sigma)
        Q = mdp.r + mdp.gamma * unc.support(mdp.P, V, sigma, mdp.can_terminate)
        best = Q.max(-1).values
        # keep the current action unless another one improves it by more than round-off
        improve = best > Q.gather(1, actions[:, None]).squeeze(1) + 1e-12 * (1 + best.abs())
        if not improve.any():
            residual = float((best - V).abs().max())
            if residual > max(tol, 1e-8):
                raise RuntimeError(f"robust policy iteration stopped with residual {residual}")
            return V, policy
        actions = torch.where(improve, Q.argmax(-1), actions)
    raise RuntimeError(f"robust policy iteration did not converge in {max_iter} iterations")


def visitation(mdp: TabularMDP, policy: Tensor, R: float, start: Tensor,
               resolvent: Resolvent | None = None) -> Tensor:
    """Contaminated discounted visitation ``d_start(s')`` (paper §3), for start distributions.

    ``d_s(s') = (1-γ+γR) Σ_t (γ(1-R))^t P(S_t = s' | S_0 = s, π)`` under the nominal kernel.
    ``start`` is (n,) or (k, n) (rows are start distributions); the result has its shape. Mass
    that terminates is lost, so the rows sum to less than 1 where the MDP terminates.
    ``resolvent`` reuses ``evaluate_policy(...).resolvent``.
    """
    policy = check_policy(mdp, policy)
    if resolvent is None:
        resolvent = contaminated_resolvent(mdp, policy, R)
    start = torch.as_tensor(start, dtype=torch.float64)
    rhs = start.T if start.ndim == 2 else start[:, None]
    d = (1.0 - mdp.gamma + mdp.gamma * R) * resolvent.solve(rhs, adjoint=True)
    return d.T if start.ndim == 2 else d[:, 0]
