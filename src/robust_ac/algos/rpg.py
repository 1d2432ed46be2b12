"""Algorithms 1 and 2: exact (smoothed) robust policy gradient ascent; ``pg`` is the same code
trained against ``train_R = 0``.

Two step rules (``algo.step``):

* ``pmd`` (the default): robust policy mirror descent, a step that does not depend on the
  reward scale. Per state, the robust gradient of Theorem 3.2 (5.1 for finite σ) is
  ``∂J/∂π(·|s) = w_s Q(s,·)`` with a weight ``w_s = (d_μ(s) + κ d_w(s)) / (1-γ+γR) >= 0``;
  PMD drops ``w_s`` and divides the advantage ``Q(s,a) - V(s)`` by the greedy gain
  ``g_s = max_b Q(s,b) - V(s)`` (``normalized_advantage``: 1 for the greedy action, clipped
  at -1 below). The direct class takes ``θ_s ← Π_Δ(θ_s + η Â_s)`` (Euclidean mirror map;
  without the clip, a projected gradient step with the per-state step size ``η / (w_s g_s)``),
  the softmax class ``logits_s ← logits_s + η Â_s`` (KL mirror map: the softmax natural
  policy gradient of Kakade 2001 with a normalized advantage). Every step improves the robust
  value in every state (the robust Bellman operator is monotone); a large ``η`` approaches
  robust policy iteration.
* ``paper``: Alg. 1 literally, ``θ ← Π_Θ(θ + α_t ∇J_μ(θ))`` with ``α_t`` from ``lr`` and
  ``schedule``; its speed scales with the rewards (and with the visitation ``d_μ``).

Ascent is on ``J_μ`` for the optimisation measure μ (uniform by default, paper §3; only the
``paper`` step uses it), evaluated on ρ by the trainer.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from robust_ac.actions import normalized_advantage
from robust_ac.algos.base import Algorithm
from robust_ac.config import ConfigError, RPGConfig
from robust_ac.gradients import robust_policy_gradient
from robust_ac.mdp import TabularMDP, evaluate_policy
from robust_ac.policies import DirectPolicy, SoftmaxPolicy, make_policy

STEPS = ("pmd", "paper")


def step_size(lr: float, schedule: str, exponent: float, t: int) -> float:
    """``α_t``: constant, or Robbins-Monro ``α_0 / (t+1)^e`` (e in (1/2, 1])."""
    if schedule == "constant":
        return lr
    if schedule == "robbins_monro":
        return lr / (t + 1) ** exponent
    raise ValueError(f"schedule must be constant or robbins_monro, got {schedule!r}")


class RobustPolicyGradient(Algorithm):
    """Exact robust policy optimisation on the model: ``pmd`` or the paper's projected
    gradient step (see the module docstring), against ``train_R`` / ``train_sigma``."""

    def __init__(self, mdp: TabularMDP, cfg: RPGConfig, model: Any, seed: int) -> None:
        self.mdp, self.cfg = mdp, cfg
        self.R, self.sigma = cfg.train_R, cfg.train_sigma
        self.step = cfg.step
        with torch.random.fork_rng(devices=[]):  # the MLP's initialisation from the seed
            torch.manual_seed(seed)
            self.policy = make_policy(model.policy, mdp.n_states, mdp.n_actions,
                                      tuple(model.policy_hidden), model.activation)
        if self.step == "pmd" and not isinstance(self.policy, DirectPolicy | SoftmaxPolicy):
            raise ConfigError(f"invalid config: algo.step=pmd with model.policy="
                              f"{model.policy}; allowed: model.policy=direct or softmax (a "
                              "table per state), or algo.step=paper for any policy class")
        if cfg.mu == "uniform":
            self.measure = torch.full((mdp.n_states,), 1.0 / mdp.n_states, dtype=torch.float64)
        else:
            self.measure = mdp.rho

    def update(self, t: int) -> dict[str, float]:
        before = self.policy.matrix().detach().clone()
        metrics = self._pmd_step(t) if self.step == "pmd" else self._gradient_step(t)
        with torch.no_grad():
            change = float((self.policy.matrix() - before).abs().max())
        return {**metrics, "losses/policy_change": change}

    def _gradient_step(self, t: int) -> dict[str, float]:
        """Alg. 1 (Alg. 2 for finite σ): ``θ ← Π_Θ(θ + α_t ∇J_μ(θ))``."""
        lr = step_size(self.cfg.lr, self.cfg.schedule, self.cfg.rm_exponent, t)
        grads = robust_policy_gradient(self.mdp, self.policy, self.R, self.sigma, self.measure)
        with torch.no_grad():
            for p, g in zip(self.policy.parameters(), grads, strict=True):
                p.add_(g, alpha=lr)
            self.policy.project_()
        grad_norm = math.sqrt(sum(float((g * g).sum()) for g in grads))
        return {"losses/grad_norm": grad_norm, "charts/learning_rate": lr}

    def _pmd_step(self, t: int) -> dict[str, float]:
        """One robust policy mirror descent step on the normalized robust advantage."""
        eta = step_size(self.cfg.eta, self.cfg.schedule, self.cfg.rm_exponent, t)
        # the size of Theorem 3.2's gradient at θ_t, logged as by the paper step
        grads = robust_policy_gradient(self.mdp, self.policy, self.R, self.sigma, self.measure)
        grad_norm = math.sqrt(sum(float((g * g).sum()) for g in grads))
        with torch.no_grad():
            pi = self.policy.matrix().detach().to(torch.float64)
            A = normalized_advantage(evaluate_policy(self.mdp, pi, self.R, self.sigma).Q, pi)
            if isinstance(self.policy, DirectPolicy):
                self.policy.theta.add_(A.to(self.policy.theta), alpha=eta)
                self.policy.project_()
            else:
                assert isinstance(self.policy, SoftmaxPolicy)
                self.policy.logits.add_(A.to(self.policy.logits), alpha=eta)
        return {"losses/grad_norm": grad_norm, "charts/learning_rate": eta}

    def tables(self) -> dict[str, Tensor]:
        with torch.no_grad():
            return {"policy": self.policy.matrix().detach().to("cpu", torch.float64).clone()}

    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
