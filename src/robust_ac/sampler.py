"""The geometric-horizon sampler of the robust actor-critic (paper Alg. 4 and 6, docs/method.md §4).

With ``T ~ Geom(1-γ+γR)`` on {0, 1, ...}, the state ``S_T`` of a nominal trajectory is
distributed as the contaminated visitation ``d_s`` (``robust_ac.mdp.visitation``); a
trajectory that terminates before ``T`` contributes 0 (the mass ``d_s`` loses). From a
critic's ``Q`` the sampler estimates (reward form, ascent)

    g = B + κ D,   B = E[Σ_a ∇π(a|S_T) Q(S_T,a)] / c from s_0 ~ ρ,
                   D = |w| E[Σ_a ∇π(a|X_T) Q(X_T,a)] / c from x_0 ~ w / |w|,

with ``c = 1-γ+γR``, ``w`` the worst-state indicator (hard) or the soft-min weights
(smoothed, Alg. 6) of ``V(s) = Σ_a π(a|s) Q(s,a)`` and ``κ = γR |d_ρ| / (c - γR |d_w|)``
(``robust_ac.targets.d_term_coefficient``). Without termination ``|w| = |d| = 1`` and
``κ = γR/(1-γ)``, the paper's constant; with termination the masses ``|d|`` are estimated by
the fractions of trajectories still alive at ``T``. All M trajectory pairs advance together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, cdf_table
from robust_ac.collector import horizon_rollout
from robust_ac.envs.protocol import BatchedEnv, Enumerable, Transition
from robust_ac.policies import GaussianPolicy, Policy
from robust_ac.surrogates import (
    LR_SAMPLES,
    MIRROR_FITS,
    clipped_ratio_surrogate,
    likelihood_ratio_surrogate,
    logit_residual,
    mirror_target,
    natural_surrogate,
    pathwise_surrogate,
    q_at_draws,
    stable_ranking,
)
from robust_ac.targets import contaminate, d_term_coefficient, split_discount, visitation_rate
from robust_ac.uncertainty import check_sigma, min_weights, soft_min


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


def rollout(env: BatchedEnv, policy: FrozenPolicy, starts: Tensor, horizons: Tensor,
            generator: torch.Generator) -> tuple[Tensor, Tensor, int]:
    """Run trajectory ``i`` from ``starts[i]`` for ``horizons[i]`` nominal steps under π
    (``robust_ac.collector.horizon_rollout``).

    Returns ``(S_T, alive, transitions)``: the final states, whether each trajectory is still
    alive at its T (not terminated), and the number of simulated transitions. The live
    trajectories of a step advance as one batch. A time limit does not stop a trajectory
    (its horizon is the discount's): it goes on from the successor
    (``Transition.final_states``).
    """
    return horizon_rollout(env, lambda t, s, rows: policy.sample(s, generator), starts,
                           horizons)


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
    transitions: int  # simulated env transitions (the rollouts and any vine rollouts)
    # ``g`` again at the same trajectory ends for the policy's current parameters (a further
    # actor step on the same sample; continuous actions draw fresh actions there)
    again: Callable[[], list[Tensor]] | None = None

    @staticmethod
    def norm(grads: list[Tensor]) -> float:
        """Euclidean norm over all parameters."""
        return math.sqrt(sum(float((g * g).sum()) for g in grads))


QFunction = Callable[[Tensor], Tensor]


def sample_robust_gradient(policy: Policy, Q: Tensor | QFunction, env: BatchedEnv,
                           gamma: float, R: float, sigma: float, pairs: int,
                           generator: torch.Generator, max_horizon: int | None = None,
                           can_terminate: bool | None = None,
                           measure: Tensor | None = None,
                           worst: tuple[Tensor, Tensor] | None = None,
                           frozen: FrozenPolicy | None = None,
                           starts: Tensor | None = None,
                           likelihood_ratio: bool | None = None,
                           natural: bool = False, pathwise: bool = False,
                           mirror: float = 0.0, clip: float = 0.0,
                           vine: int = 0, ent_coef: float = 0.0,
                           mirror_fit: str = "cross_entropy",
                           mirror_mix: float = 0.0,
                           q_previous: Tensor | QFunction | None = None) -> GradientSample:
    """Estimate ``∇J_μ`` from ``pairs`` trajectory pairs (paper Alg. 4 lines 5-15; Alg. 6).

    ``Q`` is the critic, treated as a constant: its (n, A) table on a tabular env, a
    function ``states -> Q(s, ·)``, or for a continuous-action (Gaussian) policy a function
    ``(states, actions) -> Q(s, a)``; the B and D terms then take the likelihood-ratio form
    with a leave-one-out baseline (``likelihood_ratio_surrogate``). ``worst = (W, V_W)``
    are nature's candidate states and their values ``V(s) = Σ_a π(a|s) Q(s,a)`` (the
    worst-state memory); ``None`` on a tabular env means every state. ``measure`` is the
    optimisation measure μ over the states of a tabular env that ``s_0`` is drawn from
    (paper §3; ``None``: ``ρ``, as Alg. 4); ``starts`` (``pairs`` states), if given, are
    the ``s_0`` themselves (drawn by the caller from its μ). ``likelihood_ratio`` picks the
    estimator (``None``: likelihood ratio for continuous actions, all actions otherwise).
    Pair ``j`` shares its horizon ``T^j`` between the trajectory from ``s_0`` and the one
    from ``x_0`` (hard: ``argmin_W V``; smoothed: ``x_0 ~ softmin(σ, V)`` normalised, the D
    term multiplied by the weights' mass). ``g`` is the autograd of the all-actions surrogate
    ``Σ_a π(a|S_T) Q(S_T, a)`` weighted by the alive masks. With R = 0 this is the vanilla
    actor-critic gradient (no D trajectories are run). ``clip > 0`` takes the
    likelihood-ratio form with PPO's clipped ratio (``clipped_ratio_surrogate``): the same ``g``
    at the policy's parameters, and a trust region for further steps on the same sample.
    ``vine = H > 0`` (with ``clip``) scores the drawn actions by ``H``-step rollouts from the
    ends instead of the critic (``vine_q``; the critic bootstraps their last state).
    ``ent_coef = β > 0`` (with ``clip``) adds PPO's entropy bonus ``β H(π_θ(.|S_T))`` to
    each end's clipped surrogate (Schulman et al. 2017, eq. 9), in the units of its
    normalised advantages. ``mirror = η > 0`` fits the mirror-descent target
    (``mirror_target``, from the fixed share ``mirror_mix``) by cross-entropy or, with
    ``mirror_fit="logits"``, by least squares on its log-probabilities floored at
    ``MIRROR_FLOOR`` (``logit_residual``), or with ``mirror_fit="gated"`` by least squares
    at the ends where the critic's ranking outlasts its change since ``q_previous`` (the
    critic before this iteration's TD updates; ``stable_ranking``), cross-entropy elsewhere.
    """
    sigma = check_sigma(sigma)
    check_clipped_options(clip, vine, ent_coef)
    if can_terminate is None:
        can_terminate = env.can_terminate
    if frozen is None:
        frozen = FrozenPolicy(policy, env)
    q_of = _reader(Q)
    c = visitation_rate(gamma, R)
    with torch.no_grad():
        W, V = worst if worst is not None else _all_states(env, Q, frozen)
        w = min_weights(V, sigma, can_terminate) if R > 0 else torch.zeros_like(V)
        mass = float(w.sum())
    horizons = geometric_horizons(pairs, c, generator, V.device, max_horizon)
    starts = _start_states(env, pairs, measure, starts)
    with_d = mass > 0.0
    if with_d:
        if math.isinf(sigma):
            x0 = W[int(w.argmax())].unsqueeze(0).expand(pairs, *W.shape[1:]).clone()
        else:
            x0 = W[_draw(w / mass, pairs, generator)]
        starts, horizons = torch.cat([starts, x0]), torch.cat([horizons, horizons])
    end, alive, transitions = rollout(env, frozen, starts, horizons, generator)
    live = alive.to(torch.float64)
    obs_end = env.observe(end)
    if likelihood_ratio is None:
        likelihood_ratio = policy.continuous
    alive_rho = float(live[:pairs].mean())
    alive_worst = float(live[pairs:].mean()) if with_d else math.nan
    kappa = float(d_term_coefficient(gamma, R, alive_rho, mass * alive_worst)) if with_d \
        else 0.0
    params = [p for p in policy.parameters() if p.requires_grad]
    score = None
    vine_transitions = [0]
    if vine > 0:
        with torch.no_grad():
            v_star = float(soft_min(V, sigma, can_terminate)) if R > 0 else 0.0

        def score(states: Tensor, actions: Tensor) -> Tensor:
            q, steps = vine_rollouts(env, frozen, q_of, states, actions, gamma, R, v_star,
                                     vine, generator)
            vine_transitions[0] += steps
            return q
    surrogate_of = _surrogate(policy, q_of, frozen, end, obs_end, generator, natural=natural,
                              pathwise=pathwise, likelihood_ratio=likelihood_ratio,
                              mirror=mirror, clip=clip, score=score, ent_coef=ent_coef,
                              mirror_fit=mirror_fit, mirror_mix=mirror_mix,
                              q_previous=None if q_previous is None else _reader(q_previous))
    transitions += vine_transitions[0]  # the vine scores the draws once, above

    def terms() -> tuple[list[Tensor], list[Tensor], list[Tensor]]:
        surrogate = surrogate_of()
        per_traj = surrogate * live / (c * pairs)
        B = list(torch.autograd.grad(per_traj[:pairs].sum(), params, retain_graph=with_d))
        if with_d:
            D = [mass * g for g in torch.autograd.grad(per_traj[pairs:].sum(), params)]
        else:
            D = [torch.zeros_like(p) for p in params]
        return [b + kappa * d for b, d in zip(B, D, strict=True)], B, D

    grads, B, D = terms()
    return GradientSample(grads, B, D, kappa, mass, alive_rho, alive_worst, transitions,
                          lambda: terms()[0])


def _surrogate(policy: Policy, q_of: Callable[..., Tensor], frozen: FrozenPolicy,
               end: Tensor, obs_end: Tensor, generator: torch.Generator, *, natural: bool,
               pathwise: bool, likelihood_ratio: bool,
               mirror: float, clip: float = 0.0,
               score: Callable[[Tensor, Tensor], Tensor] | None = None,
               ent_coef: float = 0.0,
               mirror_fit: str = "cross_entropy",
               mirror_mix: float = 0.0,
               q_previous: Callable[..., Tensor] | None = None) -> Callable[[], Tensor]:
    """The per-trajectory surrogate at the ends ``S_T`` for the policy's current parameters
    (ALGO LOGIC): ``Σ_a π(a|S_T) Q(S_T, a)`` (discrete, Alg. 4), its likelihood-ratio form
    (continuous, docs/method.md §5), its clipped-ratio, pathwise, natural-gradient or
    mirror-descent form. The critic at the ends is read once, for every step on this sample."""
    if clip > 0:
        return clipped_ratio_surrogate(policy, q_of, end, obs_end, generator, clip, score=score,
                                  ent_coef=ent_coef)
    if pathwise:
        return lambda: pathwise_surrogate(policy, q_of, end, obs_end, generator)
    if likelihood_ratio and not (natural or mirror > 0):
        return lambda: likelihood_ratio_surrogate(policy, q_of, end, obs_end, generator)
    if mirror_fit not in MIRROR_FITS:
        raise ValueError(f"mirror_fit is one of {', '.join(MIRROR_FITS)}, not {mirror_fit!r}")
    with torch.no_grad():
        q_end = q_of(end).detach()
    if mirror > 0:
        probs_t = frozen.probs(end)
        target = mirror_target(probs_t, q_end, mirror, mirror_mix)
        if mirror_fit == "logits":
            return lambda: -logit_residual(policy.probs(obs_end),
                                            target).square().sum(-1) / 2
        least_squares = torch.zeros(end.shape[0], dtype=torch.bool, device=q_end.device)
        if mirror_fit == "gated" and q_previous is not None:
            with torch.no_grad():
                least_squares = stable_ranking(q_end, probs_t, q_previous(end).detach())

        def fit() -> Tensor:
            probs = policy.probs(obs_end)
            cross_entropy = (target * torch.log(probs.clamp(min=1e-300))).sum(-1)
            if not bool(least_squares.any()):
                return cross_entropy
            logits = -logit_residual(probs, target).square().sum(-1) / 2
            return torch.where(least_squares, logits, cross_entropy)
        return fit
    if natural:
        return lambda: natural_surrogate(policy, q_end, obs_end)
    return lambda: (policy.probs(obs_end) * q_end).sum(-1)


def check_clipped_options(clip: float, vine: int, ent_coef: float) -> None:
    """Vine rollouts (``vine > 0``) and the entropy bonus (``ent_coef > 0``) belong to the
    clipped step (``clip > 0``): the one home of this rule (the config check calls it with
    ``clip = algo.clip_range`` where ``algo.actor_step=clipped``, else 0)."""
    if ent_coef > 0 and clip <= 0:
        raise ValueError("ent_coef > 0 is the clipped step's entropy bonus: set clip > 0 "
                         "(algo.actor_step=clipped)")
    if vine > 0 and clip <= 0:
        raise ValueError("vine rollouts (algo.vine_horizon > 0) score the clipped step's "
                         "draws: set clip > 0 (algo.actor_step=clipped)")


def _reader(Q: Tensor | QFunction) -> Callable[..., Tensor]:
    """``states -> Q(s, ·)`` for a critic given as a Q table (indexed, no gradient) or as a
    function."""
    return Q.detach().__getitem__ if isinstance(Q, Tensor) else Q


def _draw(weights: Tensor, size: int, generator: torch.Generator) -> Tensor:
    """``size`` i.i.d. indices from the normalised ``weights`` (inverse CDF)."""
    cum = torch.cumsum(weights.to(torch.float64), 0)
    cum = cum / cum[-1]
    u = torch.rand(size, generator=generator, device=weights.device, dtype=torch.float64)
    return torch.searchsorted(cum, u, right=True).clamp_(max=weights.shape[0] - 1)


def vine_q(env: BatchedEnv, frozen: FrozenPolicy, q_of: Callable[..., Tensor],
           states: Tensor, actions: Tensor, gamma: float, R: float, v_star: float,
           horizon: int, generator: torch.Generator) -> Tensor:
    """``Q(S_i, A_ki)`` (K, B) from ``horizon``-step nominal rollouts (TRPO's "vine",
    Schulman et al. 2015 §5.2): copy ``k`` of state ``i`` takes ``A_ki`` first, then π, and
    scores the robust return of Alg. 3's operator unrolled ``H`` times,
    ``Σ_{t<H} (γ(1-R))^t alive_t (r_t + γR V*) + (γ(1-R))^H alive_H V(S_H)``, with the
    critic's ``V = E_π Q`` at the last state and ``V*`` held fixed (the same fixed point as
    the critic's TD). The K copies of one state share their policy noise at every step
    (common random numbers), so on deterministic dynamics their difference is the effect of
    the first action alone. A time limit does not stop a copy (as ``rollout``).
    ``vine_rollouts`` computes it and counts the simulated transitions."""
    return vine_rollouts(env, frozen, q_of, states, actions, gamma, R, v_star, horizon,
                         generator)[0]


@torch.no_grad()
def vine_rollouts(env: BatchedEnv, frozen: FrozenPolicy, q_of: Callable[..., Tensor],
                  states: Tensor, actions: Tensor, gamma: float, R: float, v_star: float,
                  horizon: int, generator: torch.Generator) -> tuple[Tensor, int]:
    """``(vine_q(...), transitions)``. With discrete actions one rollout runs per distinct
    first action of a state (copies that draw the same ``A_ki`` share it: with the shared
    policy noise they are the same rollout on deterministic dynamics, and on stochastic ones
    each copy's score keeps its mean ``Q(S_i, A_ki)`` and the leave-one-out baseline of the
    others stays independent of ``A_ki``); a rollout stops being simulated once it
    terminates (it scores 0 from there)."""
    k, b = actions.shape[0], states.shape[0]
    policy = frozen.policy
    if frozen.continuous:  # row k*b + i: copy k of state i
        owner = torch.arange(b, device=states.device).repeat(k)
        a = actions.reshape(k * b, *actions.shape[2:])
    else:  # one row per distinct (i, A_ki), ordered by i
        n_actions = int(env.action_space.n)  # type: ignore[attr-defined]
        drawn = torch.zeros(b, n_actions, dtype=torch.bool, device=states.device)
        drawn[torch.arange(b, device=states.device).expand(k, b), actions] = True
        owner, first = drawn.nonzero(as_tuple=True)
        a = first
    rows = owner.shape[0]
    _, g = split_discount(gamma, R)
    ret = torch.zeros(rows, dtype=torch.float64, device=states.device)
    disc = [1.0]

    def act(t: int, s: Tensor, live: Tensor) -> Tensor:
        """The first actions, then π's with one noise draw per state shared by its copies."""
        if t == 0:
            return a
        own = owner[live]
        if frozen.continuous:
            assert isinstance(policy, GaussianPolicy)
            mean = policy.mean(env.observe(s))
            eps = torch.randn((b, mean.shape[-1]), generator=generator, dtype=mean.dtype,
                              device=mean.device)
            return policy.clip(mean + policy.log_std.exp() * eps[own])
        cum = cdf_table(frozen.probs(s))
        u = torch.rand(b, 1, generator=generator, device=cum.device, dtype=cum.dtype)
        return torch.searchsorted(cum, u[own], right=True).squeeze(1).clamp_(
            max=cum.shape[1] - 1)

    def score(live: Tensor, step: Transition) -> None:
        """``γ'^t (r_t + γR V*)`` of the rows that took step t (the robust reward)."""
        reward, _ = contaminate(step.rewards.to(torch.float64), gamma, R, v_star)
        ret[live] += disc[0] * reward
        disc[0] *= g

    horizons = torch.full((rows,), horizon, dtype=torch.long, device=states.device)
    end, alive, transitions = horizon_rollout(env, act, states[owner], horizons, score)
    if bool(alive.any()):  # the critic bootstraps the rollouts alive at H
        live, s = torch.nonzero(alive).squeeze(1), end[alive]
        if frozen.continuous:
            assert isinstance(policy, GaussianPolicy)
            draws = policy.clip(policy.sample_raw(env.observe(s), generator, LR_SAMPLES))
            v_end = q_at_draws(q_of, s, draws).mean(0)
        else:
            v_end = (frozen.probs(s) * q_of(s)).sum(-1)
        ret[live] += disc[0] * v_end.to(torch.float64)
    if frozen.continuous:
        return ret.view(k, b), transitions
    table = torch.zeros(b, n_actions, dtype=torch.float64, device=states.device)
    table[owner, first] = ret
    return table.gather(1, actions.T).T, transitions


def _all_states(env: BatchedEnv, Q: Tensor | QFunction,
                frozen: FrozenPolicy) -> tuple[Tensor, Tensor]:
    """Every state of a tabular env and its value ``Σ_a π(a|s) Q(s,a)`` (Q a table)."""
    if not isinstance(Q, Tensor) or frozen.table is None or not isinstance(env, Enumerable):
        raise ValueError("worst=(states, values) is needed unless Q is a table of a tabular env")
    return env.all_states(), (frozen.table * Q.detach()).sum(-1)


def _start_states(env: BatchedEnv, pairs: int, measure: Tensor | None,
                  starts: Tensor | None) -> Tensor:
    """``s_0`` of the B trajectories: ``starts`` as given, else ``pairs`` draws from μ
    (``measure`` over a tabular env's states) or ρ."""
    if starts is not None:
        if starts.shape[0] != pairs:
            raise ValueError(f"starts must hold {pairs} states, got {starts.shape[0]}")
        return starts
    if measure is None:
        return env.reset(pairs)
    if not isinstance(env, Enumerable):
        raise ValueError("an optimisation measure needs a tabular env")
    return env.sample_states(measure, pairs)
