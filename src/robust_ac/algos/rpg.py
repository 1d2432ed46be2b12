"""Algorithms 1 and 2: projected (smoothed) robust policy gradient ascent with the exact
gradient; ``pg`` is the same code trained against ``train_R = 0``."""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from robust_ac.algos.base import Algorithm
from robust_ac.gradients import robust_policy_gradient
from robust_ac.mdp import TabularMDP
from robust_ac.policies import make_policy


def step_size(lr: float, schedule: str, exponent: float, t: int) -> float:
    """``α_t``: constant, or Robbins-Monro ``α_0 / (t+1)^e`` (e in (1/2, 1])."""
    if schedule == "constant":
        return lr
    if schedule == "robbins_monro":
        return lr / (t + 1) ** exponent
    raise ValueError(f"schedule must be constant or robbins_monro, got {schedule!r}")


class RobustPolicyGradient(Algorithm):
    """``θ ← Π_Θ(θ + α_t ∇J_μ(θ))`` with ``∇J`` from Theorem 3.2 (or 5.1 for finite σ).

    Ascent on ``J_μ`` for the optimisation measure μ (uniform by default), evaluated on the
    performance measure ρ by the trainer (paper §3).
    """

    def __init__(self, mdp: TabularMDP, cfg: Any, model: Any, seed: int) -> None:
        self.mdp, self.cfg = mdp, cfg
        self.R, self.sigma = float(cfg.train_R), float(cfg.train_sigma)
        with torch.random.fork_rng(devices=[]):  # the MLP's initialisation from the seed
            torch.manual_seed(seed)
            self.policy = make_policy(model.policy, mdp.n_states, mdp.n_actions,
                                      tuple(model.policy_hidden), model.activation)
        if cfg.mu == "uniform":
            self.measure = torch.full((mdp.n_states,), 1.0 / mdp.n_states, dtype=torch.float64)
        else:
            self.measure = mdp.rho

    def update(self, t: int) -> dict[str, float]:
        lr = step_size(self.cfg.lr, self.cfg.schedule, self.cfg.rm_exponent, t)
        grads = robust_policy_gradient(self.mdp, self.policy, self.R, self.sigma, self.measure)
        with torch.no_grad():
            for p, g in zip(self.policy.parameters(), grads, strict=True):
                p.add_(g, alpha=lr)
            self.policy.project_()
        grad_norm = math.sqrt(sum(float((g * g).sum()) for g in grads))
        return {"losses/grad_norm": grad_norm, "charts/learning_rate": lr}

    def tables(self) -> dict[str, Tensor]:
        with torch.no_grad():
            return {"policy": self.policy.matrix().detach().to("cpu", torch.float64).clone()}

    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
