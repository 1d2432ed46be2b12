"""The actor's surrogates at the geometric-horizon trajectories' ends (``robust_ac.sampler``).

Each is a function of the policy's current parameters whose gradient is the actor step
(Alg. 4's all-actions ``Σ_a π(a|S) Q(S,a)`` stays in the sampler): the likelihood-ratio form
with a leave-one-out baseline (continuous actions, docs/method.md §5), PPO's clipped-ratio
form of it (``losses.clipped_surrogate``), the pathwise (reparameterised) form, the softmax
natural-gradient form, and the mirror-descent target with its fits (cross-entropy, the
logits' least squares, the gate ``stable_ranking``); ``policy_entropy`` is the entropy bonus.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import torch
from torch import Tensor

from robust_ac.actions import cdf_table, normalized_advantage, sample_from_cdf
from robust_ac.losses import clipped_surrogate
from robust_ac.policies import GaussianPolicy, Policy

MIRROR_FITS = ("cross_entropy", "logits", "gated")  # how π_θ is fitted to the mirror target
MIRROR_FLOOR = 1e-9  # the logits fit floors the target's probabilities here (bounds the logits)


def mirror_target(probs: Tensor, q: Tensor, eta: float, mix: float = 0.0) -> Tensor:
    """The policy mirror-descent step at states ``S`` (B, A): ``π'(·|S) ∝ π(·|S) exp(η Â)``
    with the scale-free normalized advantage ``Â`` of rpg's default step
    (``robust_ac.actions.normalized_advantage``). The ``mirror`` actor step fits π_θ to it
    by ascent on ``Σ_a π'(a|S) log π_θ(a|S)`` (the cross-entropy; its gradient with respect
    to the logits at θ_t is ``π' - π_t``, which vanishes where π_t is already greedy)."""
    if probs.dim() != 2:
        raise ValueError("the mirror actor step needs a discrete (softmax) policy")
    A = normalized_advantage(q.to(torch.float64), probs.to(torch.float64))
    base = probs.to(torch.float64)
    if mix > 0:  # fixed share: the step starts from π_t mixed with the uniform policy
        base = (1.0 - mix) * base + mix / base.shape[-1]
    logits = torch.log(base.clamp(min=1e-300)) + eta * A
    return torch.softmax(logits, -1).to(q.dtype)


def stable_ranking(q: Tensor, probs: Tensor, q_previous: Tensor) -> Tensor:
    """The states (B,) where the critic's greedy gain ``max_a Q(s,a) - Σ_a π(a|s) Q(s,a)``
    exceeds ``2 max_a |Q(s,a) - Q_prev(s,a)|``: a change of the critic as large as its last
    one (``Q_prev``: before this iteration's TD updates) could not make π's actions as good
    as the greedy one. ``mirror_fit="gated"`` fits the logits there, where the ranking is
    signal rather than the critic's own noise."""
    gain = q.max(-1).values - (probs.to(q.dtype) * q).sum(-1)
    change = (q - q_previous.to(q.dtype)).abs().max(-1).values
    return gain > 2.0 * change


def logit_residual(probs: Tensor, target: Tensor) -> Tensor:
    """``c(log π_θ) - c(max(log π', log MIRROR_FLOOR))`` (B, A), ``c`` centring over the
    actions: the residual of the least-squares fit of the policy's logits to the mirror
    target's. Its
    gradient with respect to the logits is the residual itself at every action (the
    cross-entropy's, ``π' - π_θ``, vanishes where both are small), so a state that is
    deterministic on a worse action still moves by ``η`` per step in logit space (Q-NPG,
    Agarwal et al. 2021, fitted over all actions); the floor bounds the logits."""
    log_pi = torch.log(probs.clamp(min=1e-300))
    goal = torch.log(target.clamp(min=1e-300)).clamp(min=math.log(MIRROR_FLOOR))
    return (log_pi - log_pi.mean(-1, keepdim=True)) - (goal - goal.mean(-1, keepdim=True))


def natural_surrogate(policy: Policy, q: Tensor, obs: Tensor) -> Tensor:
    """``Σ_a (Q(S,a) - mean_a' Q(S,a')) log π(a|S)`` (B,): its gradient with respect to the
    logits of π(.|S) is the centred ``Q(S,·)``, the softmax natural-gradient direction
    (Kakade 2001; exact NPG for a tabular softmax policy), carried through the network by
    the chain rule. Unlike ``Σ_a π(a|S) Q(S,a)`` it does not vanish where π(a|S) does."""
    if policy.continuous:
        raise ValueError("the natural actor step needs a discrete (softmax) policy")
    adv = q - q.mean(-1, keepdim=True)  # q: the critic's (B, A) rows, no gradient
    logp = torch.log(policy.probs(obs).clamp(min=1e-300))
    return (adv * logp).sum(-1)


def pathwise_surrogate(policy: Policy, q_of: Callable[..., Tensor], states: Tensor,
                        obs: Tensor, generator: torch.Generator,
                        samples: int = 4) -> Tensor:
    """``mean_k Q(S, clip(μ_θ(S) + σ_θ ε_k))`` (B,), ``ε_k ~ N(0, I)``: the pathwise
    (reparameterised) form of ``E_{a~π_θ} Q(S, a)`` for a Gaussian policy, differentiated
    through the critic's action input (as DDPG/SAC); unbiased for the same ``∇`` as the
    likelihood-ratio form where Q is differentiable in a (a clipped coordinate has
    derivative 0, as the executed action does not move)."""
    if not isinstance(policy, GaussianPolicy):
        raise ValueError("the pathwise actor step needs a Gaussian policy (continuous actions)")
    mean = policy.mean(obs)
    eps = torch.randn((samples, *mean.shape), generator=generator, dtype=mean.dtype,
                      device=mean.device)
    actions = policy.clip(mean + policy.log_std.exp() * eps)  # (K, B, d), with gradient
    return q_at_draws(q_of, states, actions).mean(0)


LR_SAMPLES = 4  # actions per state of the likelihood-ratio estimator (leave-one-out baseline)


def likelihood_ratio_surrogate(policy: Policy, q_of: Callable[..., Tensor], states: Tensor,
                                obs: Tensor, generator: torch.Generator,
                                samples: int = LR_SAMPLES) -> Tensor:
    """``mean_k log π(A_k|S) (Q(S, A_k) - b_k(S))`` (B,), ``A_k ~ π(.|S)`` i.i.d.; its
    gradient is unbiased for ``∇ E_{a~π} Q(S, a)``: the baseline ``b_k`` is the mean of the
    other draws' Q, which does not depend on ``A_k`` (the leave-one-out baseline)."""
    if not policy.continuous:  # discrete: draws from π(.|S), Q from its (B, A) rows
        probs = policy.probs(obs)
        cum = cdf_table(probs)
        actions = torch.stack([sample_from_cdf(cum, generator) for _ in range(samples)])
        with torch.no_grad():
            q = q_of(states).detach().gather(1, actions.T).T  # (K, B)
            baseline = (q.sum(0, keepdim=True) - q) / (samples - 1)
        logp = torch.log(probs.gather(1, actions.T).T)
        return (logp * (q - baseline)).mean(0)
    assert isinstance(policy, GaussianPolicy)
    raw = policy.sample_raw(obs, generator, samples)  # (K, B, d), unclipped
    k = raw.shape[0]
    with torch.no_grad():
        q = q_at_draws(q_of, states, policy.clip(raw))
        baseline = (q.sum(0, keepdim=True) - q) / (k - 1)
    return (policy.log_prob(obs, raw) * (q - baseline)).mean(0)


def clipped_ratio_surrogate(policy: Policy, q_of: Callable[..., Tensor], states: Tensor,
                       obs: Tensor, generator: torch.Generator, clip: float,
                       samples: int = LR_SAMPLES,
                       score: Callable[[Tensor, Tensor], Tensor] | None = None,
                       ent_coef: float = 0.0) -> Callable[[], Tensor]:
    """PPO's clipped form of the likelihood-ratio surrogate (Schulman et al. 2017, eq. 7):
    ``K`` actions ``A_k ~ π_t(.|S)`` are drawn once, with advantages
    ``Â_k = (Q(S, A_k) - b_k(S)) / std(Q - b)`` (``b_k`` the leave-one-out baseline, the std
    over the whole sample: one positive scale per sample, so the direction is that of the
    likelihood-ratio estimator), and the returned function gives, for the policy's current
    θ, ``mean_k min(r_k Â_k, clip(r_k, 1-ε, 1+ε) Â_k)`` (B,) with
    ``r_k = π_θ(A_k|S) / π_t(A_k|S)``. At ``θ = θ_t`` its gradient is the likelihood-ratio
    estimator's (``r_k = 1``; the clip is inactive); further steps on the same draws stop
    moving a draw's probability once its ratio leaves ``[1-ε, 1+ε]`` (the trust region
    that lets one sample carry many steps). ``score(states, executed (K, B, ...)) -> (K, B)``,
    if given, replaces the critic's ``Q(S, A_k)`` (``vine_q``). ``ent_coef = β`` adds
    ``β H(π_θ(.|S))`` (PPO's entropy bonus; ``policy_entropy``)."""
    with torch.no_grad():
        if policy.continuous:
            assert isinstance(policy, GaussianPolicy)
            actions = policy.sample_raw(obs, generator, samples)  # (K, B, d), unclipped
            k = actions.shape[0]
            q = (score or partial(q_at_draws, q_of))(states, policy.clip(actions))
        else:
            cum = cdf_table(policy.probs(obs))
            actions = torch.stack([sample_from_cdf(cum, generator) for _ in range(samples)])
            q = (score(states, actions) if score is not None
                 else q_of(states).detach().gather(1, actions.T).T)  # (K, B)
            k = samples
        adv = q - (q.sum(0, keepdim=True) - q) / (k - 1)
        adv = adv / adv.std().clamp_min(1e-12)

    def log_prob(probs: Tensor | None) -> Tensor:
        if policy.continuous:
            assert isinstance(policy, GaussianPolicy)
            return policy.log_prob(obs, actions)
        assert probs is not None
        return torch.log(probs.gather(1, actions.T).T.clamp(min=1e-300))

    def current_probs() -> Tensor | None:  # one forward pass per step (discrete)
        return None if policy.continuous else policy.probs(obs)

    with torch.no_grad():
        old = log_prob(current_probs())

    def surrogate() -> Tensor:
        probs = current_probs()
        ratio = torch.exp(log_prob(probs) - old)
        clipped = clipped_surrogate(ratio, adv, clip).mean(0)
        if ent_coef > 0:
            clipped = clipped + ent_coef * policy_entropy(policy, obs, probs)
        return clipped
    return surrogate


def policy_entropy(policy: Policy, obs: Tensor, probs: Tensor | None = None) -> Tensor:
    """``H(π_θ(.|s))`` (B,) with gradient: ``-Σ_a π log π`` (discrete; ``probs``, if given,
    are ``π_θ(.|obs)`` already computed), or the Gaussian's ``Σ_d (log σ_d + ½ log 2πe)``
    before the clip to the Box (continuous)."""
    if policy.continuous:
        assert isinstance(policy, GaussianPolicy)
        log_std = policy.log_std.expand(obs.shape[0], -1)
        return (log_std + 0.5 * math.log(2 * math.pi * math.e)).sum(-1)
    p = policy.probs(obs) if probs is None else probs
    return -(p * torch.log(p.clamp(min=1e-300))).sum(-1)


def q_at_draws(q_of: Callable[..., Tensor], states: Tensor, actions: Tensor) -> Tensor:
    """``Q(S_i, A_ki)`` (K, B) for states (B, ...) and K actions each (K, B, d), in one
    call of the critic ``q_of(states, actions)`` on the K x B pairs."""
    k, b = actions.shape[0], actions.shape[1]
    rep = states.unsqueeze(0).expand(k, *states.shape).reshape(k * b, *states.shape[1:])
    return q_of(rep, actions.reshape(k * b, *actions.shape[2:])).view(k, b)
