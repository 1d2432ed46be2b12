"""The R-contaminated TD target as the nominal one, and robust GAE (docs/method.md §6).

Under R-contamination the robust Bellman equation of a policy is
``V(s) = E[r + γ(1-R)(1 - term) V(s') + γR m]`` with ``m`` nature's worst value (the hard
min or σ soft-min over its choices: the states, and ⊥ with value 0 wherever the env can
terminate; ``robust_ac.uncertainty.soft_min``). That is the nominal equation with the reward
``r' = r + γR m`` and the discount ``γ' = γ(1-R)`` (``contaminate``); the ``γR m`` part stays
on a terminating step, since nature can still redirect it. Every model-free robust target is
the plain formula fed with ``(r', γ')``: robust TD errors and robust GAE(λ) here, the robust
SAC target likewise.
"""

from __future__ import annotations

import torch
from torch import Tensor


def contaminate(rewards: Tensor, gamma: float, R: float, worst: Tensor | float
                ) -> tuple[Tensor, float]:
    """``(r + γR m, γ(1-R))``: the R-contaminated reward and discount of a nominal step."""
    if not 0.0 <= R < 1.0:
        raise ValueError(f"R must lie in [0, 1), got {R}")
    return rewards + gamma * R * worst, gamma * (1.0 - R)


def td_errors(rewards: Tensor, values: Tensor, next_values: Tensor, terminated: Tensor,
              gamma: float, R: float, worst: Tensor | float) -> Tensor:
    """Robust TD errors ``δ_t = r_t + γR m + γ(1-R)(1 - term_t) V(s'_t) - V(s_t)``.

    ``next_values`` is ``V`` at the successor before any reset (a time-limit end bootstraps
    from its final state); a terminated step bootstraps its nominal part with 0.
    """
    reward, discount = contaminate(rewards, gamma, R, worst)
    return reward + discount * (~terminated).to(values.dtype) * next_values - values


def gae(deltas: Tensor, episode_ends: Tensor, discount: float, lam: float) -> Tensor:
    """GAE(λ) of time-major TD errors (T, B): ``A_t = δ_t + discount λ (1 - end_t) A_{t+1}``.

    ``episode_ends`` (T, B) marks the steps after which a copy starts a new episode
    (terminated, truncated or restarted): the sum stops there. With robust TD errors and
    ``discount = γ(1-R)`` this is robust GAE; at R = 0 it is Schulman et al.'s GAE.
    """
    advantages = torch.zeros_like(deltas)
    running = torch.zeros_like(deltas[0])
    carry = (~episode_ends).to(deltas.dtype) * (discount * lam)
    for t in range(deltas.shape[0] - 1, -1, -1):
        running = deltas[t] + carry[t] * running
        advantages[t] = running
    return advantages


def soft_q_target(rewards: Tensor, next_q: Tensor, next_log_prob: Tensor,
                  terminated: Tensor, alpha: Tensor | float, gamma: float, R: float,
                  worst: Tensor | float) -> Tensor:
    """The robust soft-Q target of SAC (docs/method.md §7):
    ``y = r + γR m + γ(1-R)(1 - term)(min_i Q̄_i(s', a') - α log π(a'|s'))``.

    ``next_q`` (members, B) are the target critics at ``(s', a')``, ``a' ~ π(.|s')`` with
    ``next_log_prob`` (B,); ``s'`` is the successor before any reset (a time-limit end
    bootstraps from its final state); ``m`` is nature's worst soft value. At R = 0 this is
    SAC's target (Haarnoja et al. 2018, SB3's ``SAC.train``).
    """
    reward, discount = contaminate(rewards, gamma, R, worst)
    soft = next_q.min(dim=0).values - alpha * next_log_prob
    return reward + discount * (~terminated).to(soft.dtype) * soft
