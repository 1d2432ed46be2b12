"""What the robust problem of a tabular model looks like: the robust optimum ``J*_R``, the
nominal optimum ``J*_0``, the worst case at ``R`` of the nominal-optimal policy (the price of
non-robustness), the uniform policy's worst case, how far apart the two optimal policies are
(``diagnose``), and the report and one-sentence verdict ``robust-ac-diagnose`` prints
(``format_report``, ``verdict``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from robust_ac.mdp import TabularMDP, robust_value, robust_value_iteration
from robust_ac.uncertainty import RContamination

_TIE_TOL = 1e-9


@dataclass(frozen=True)
class Diagnosis:
    """The figures ``robust-ac-diagnose`` prints (``J`` values are ``ρ·V``)."""

    n_states: int
    n_actions: int
    can_terminate: bool
    gamma: float
    R: float
    J_robust: float  # J*_R: the robust optimum
    J_nominal: float  # J*_0: the nominal optimum (R = 0)
    J_nominal_policy_at_R: float  # worst-case J at R of the nominal-optimal policy
    J_uniform_at_R: float  # worst-case J at R of the uniform policy
    differ_states: int  # states where the two optimal (deterministic) policies differ
    strictly_worse_states: int  # ... where the nominal action is strictly worse at R
    nominal_tie_states: int  # states with several nominal-optimal actions

    @property
    def price(self) -> float:
        """Price of non-robustness ``J*_R − J_R(π*_0)`` (>= 0)."""
        return self.J_robust - self.J_nominal_policy_at_R

    @property
    def relative_price(self) -> float:
        """The price relative to ``|J*_R|`` (``inf`` when ``J*_R = 0`` and the price is not)."""
        if self.J_robust == 0.0:
            return 0.0 if self.price == 0.0 else float("inf")
        return self.price / abs(self.J_robust)


def _near_max(Q: torch.Tensor) -> torch.Tensor:
    """Boolean (n, A): the actions within round-off of each state's best."""
    best = Q.max(-1, keepdim=True).values
    return Q >= best - _TIE_TOL * (1.0 + best.abs())


def diagnose(mdp: TabularMDP, R: float) -> Diagnosis:
    """Compute the robust-vs-nominal figures of ``mdp`` at radius ``R`` (hard min)."""
    R = RContamination(R).R
    V_R, pi_R = robust_value_iteration(mdp, R)
    V_0, pi_0 = robust_value_iteration(mdp, 0.0)
    rho = mdp.rho
    uniform = torch.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions,
                         dtype=torch.float64)
    Q_R = mdp.r + mdp.gamma * RContamination(R).support(mdp.P, V_R, can_terminate=mdp.can_terminate)
    Q_0 = mdp.r + mdp.gamma * torch.einsum("sat,t->sa", mdp.P, V_0)
    a_R, a_0 = pi_R.argmax(-1), pi_0.argmax(-1)
    nominal_ok_at_R = _near_max(Q_R).gather(1, a_0[:, None]).squeeze(1)
    return Diagnosis(
        n_states=mdp.n_states, n_actions=mdp.n_actions, can_terminate=mdp.can_terminate,
        gamma=mdp.gamma, R=R,
        J_robust=float(rho @ V_R), J_nominal=float(rho @ V_0),
        J_nominal_policy_at_R=float(rho @ robust_value(mdp, pi_0, R)),
        J_uniform_at_R=float(rho @ robust_value(mdp, uniform, R)),
        differ_states=int((a_R != a_0).sum()),
        strictly_worse_states=int((~nominal_ok_at_R).sum()),
        nominal_tie_states=int((_near_max(Q_0).sum(-1) > 1).sum()),
    )


def format_report(d: Diagnosis, env_name: str) -> str:
    """The human-readable report ``robust-ac-diagnose`` prints."""
    rel = f"{100 * d.relative_price:.4g} % of |J*_R|"
    rows = [
        ("states", f"{d.n_states}"),
        ("actions", f"{d.n_actions}"),
        ("can terminate", "yes" if d.can_terminate else "no"),
        ("robust optimum J*_R", f"{d.J_robust:.10g}"),
        ("nominal optimum J*_0 (R=0)", f"{d.J_nominal:.10g}"),
        ("nominal-optimal policy, worst-case J at R", f"{d.J_nominal_policy_at_R:.10g}"),
        ("price of non-robustness", f"{d.price:.10g}  ({rel})"),
        ("uniform policy, worst-case J at R", f"{d.J_uniform_at_R:.10g}"),
        ("optimal policies differ in", f"{d.differ_states} of {d.n_states} states"),
        ("  nominal action strictly worse at R in", f"{d.strictly_worse_states} states"),
        ("  states with tied nominal-optimal actions", f"{d.nominal_tie_states}"),
    ]
    width = max(len(k) for k, _ in rows)
    head = f"robust-ac diagnose: env={env_name}  gamma={d.gamma:g}  R={d.R:g}  (J = rho . V)"
    return "\n".join([head, *(f"  {k:<{width}}  {v}" for k, v in rows),
                      f"verdict: {verdict(d)}"])


def verdict(d: Diagnosis) -> str:
    """One sentence for a newcomer: do the robust and the nominal optimum differ at ``R``?

    "Coincide" means a price within round-off (``1e-9 (1 + |J*_R|)``); a price under 1 % of
    ``|J*_R|`` "matters little". Without termination the robust optimum is the nominal one
    at discount ``γ(1-R)`` (docs/method.md §2), which the sentence then says.
    """
    if d.price <= 1e-9 * (1.0 + abs(d.J_robust)):
        if d.differ_states == 0:
            text = "the optima coincide (the nominal-optimal policy is robust-optimal)"
        elif d.strictly_worse_states == 0:
            text = f"the optima coincide ({d.differ_states} states differ, all ties)"
        else:
            text = (f"the optima coincide from rho ({d.differ_states} states differ; in "
                    f"{d.strictly_worse_states} of them the nominal action is worse at R, "
                    "but they do not change J)")
    else:
        share = ("J*_R = 0" if math.isinf(d.relative_price)
                 else f"{100 * d.relative_price:.3g}% of |J*_R|")
        lead = ("robustness matters here" if d.relative_price >= 0.01
                else "robustness matters little here")
        text = (f"{lead}: the nominal optimum loses {d.price:.4g} ({share}) under the worst "
                f"case; the robust optimum acts differently in {d.differ_states} of "
                f"{d.n_states} states")
    if not d.can_terminate:
        text += (f". Without termination the robust optimum is the nominal optimum at "
                 f"discount gamma(1-R) = {d.gamma * (1 - d.R):.4g}")
    return text
