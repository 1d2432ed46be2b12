"""Exact evaluation on a tabular model: worst-case J at the run's R, nominal J, J* and the
scores, and the diagnostics that need the model (the critic's error against the true
robust Q, RARL's adversary against the true worst state)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor

from robust_ac.mdp import (
    TabularMDP,
    robust_objective,
    robust_q,
    robust_value,
    robust_value_iteration,
)


def relative_gap(J_star: float, J: float) -> float:
    """``(J* - J) / |J*|`` (the absolute gap when ``J* = 0``)."""
    gap = J_star - J
    return gap if abs(J_star) < 1e-12 else gap / abs(J_star)


def greedy_policy(policy: Tensor) -> Tensor:
    """The deterministic policy (n, A) that plays each state's most likely action (the
    first of ties), as ``torch.argmax``."""
    eye = torch.eye(policy.shape[1], dtype=torch.float64, device=policy.device)
    return eye[policy.argmax(-1)]


@dataclass
class Evaluator:
    """Scores policies of ``mdp`` exactly at radius ``R`` (hard min: the real robust objective).

    ``normalized_score = (J - J_uniform) / (J* - J_uniform)``: 0 is the uniform policy, 1 the
    robust optimum; ``relative_gap = (J* - J) / |J*|``. ``J_star`` comes from robust value
    iteration. ``train_R``/``train_sigma`` are what the algorithm's critic estimates.
    """

    mdp: TabularMDP
    R: float
    train_R: float = 0.0
    train_sigma: float = math.inf
    J_star: float = field(init=False)
    J_uniform: float = field(init=False)

    def __post_init__(self) -> None:
        V_star, _ = robust_value_iteration(self.mdp, self.R)
        self.J_star = float(self.mdp.rho @ V_star)
        uniform = torch.full((self.mdp.n_states, self.mdp.n_actions), 1.0 / self.mdp.n_actions,
                             dtype=torch.float64)
        self.J_uniform = float(robust_objective(self.mdp, uniform, self.R))

    def score(self, J: float) -> float:
        """The normalized score of a worst-case J (1.0 when ``J* = J_uniform``)."""
        gap = self.J_star - self.J_uniform
        return 1.0 if abs(gap) < 1e-12 else (J - self.J_uniform) / gap

    def relative_gap(self, J: float) -> float:
        """``(J* - J) / |J*|`` of a worst-case J (``relative_gap``)."""
        return relative_gap(self.J_star, J)

    def __call__(self, policy: Tensor) -> dict[str, float]:
        """Metrics of ``policy`` (n, A), keyed by TensorBoard tag; ``greedy_*`` score its
        arg-max policy (``greedy_policy``: what ``predict(obs, deterministic=True)`` plays)."""
        with torch.no_grad():
            J = float(robust_objective(self.mdp, policy, self.R))
            nominal = float(robust_objective(self.mdp, policy, 0.0))
            J_greedy = float(robust_objective(self.mdp, greedy_policy(policy), self.R))
        return {"robust/worst_case_J": J, "robust/nominal_J": nominal,
                "robust/J_star": self.J_star, "robust/normalized_score": self.score(J),
                "robust/relative_gap": self.relative_gap(J),
                "robust/greedy_worst_case_J": J_greedy,
                "robust/greedy_relative_gap": self.relative_gap(J_greedy)}

    def tables(self, tables: dict[str, Tensor]) -> dict[str, float]:
        """Metrics of an algorithm's ``tables()``: the policy's scores and, where present,
        ``losses/critic_sup_error`` (``max |Q_t - Q^{π_t}|`` at the training radius) and
        ``rarl/adversary_on_worst`` (mean over states of ν(s_worst|s), 1 when the adversary
        plays the R-contamination worst case of π at the training radius)."""
        out = self(tables["policy"])
        if "critic" in tables:
            exact = robust_q(self.mdp, tables["critic_policy"], self.train_R, self.train_sigma)
            out["losses/critic_sup_error"] = float((tables["critic"] - exact).abs().max())
        if "adversary" in tables:
            worst = int(robust_value(self.mdp, tables["policy"], self.train_R).argmin())
            out["rarl/adversary_on_worst"] = float(tables["adversary"][:, worst].mean())
        return out
