"""Exact evaluation of a policy: worst-case J at the run's R, nominal J, J* and the score."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor

from robust_ac.mdp import TabularMDP, robust_objective, robust_value_iteration


@dataclass
class Evaluator:
    """Scores policies of ``mdp`` exactly at radius ``R`` (hard min: the real robust objective).

    ``normalized_score = (J - J_uniform) / (J* - J_uniform)``: 0 is the uniform policy, 1 the
    robust optimum. ``J_star`` comes from robust value iteration.
    """

    mdp: TabularMDP
    R: float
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

    def __call__(self, policy: Tensor) -> dict[str, float]:
        """Metrics of ``policy`` (n, A), keyed by TensorBoard tag."""
        with torch.no_grad():
            J = float(robust_objective(self.mdp, policy, self.R))
            nominal = float(robust_objective(self.mdp, policy, 0.0))
        return {"robust/worst_case_J": J, "robust/nominal_J": nominal,
                "robust/J_star": self.J_star, "robust/normalized_score": self.score(J)}
