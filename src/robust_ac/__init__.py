"""robust-ac: robust policy gradient and robust actor-critic (Wang & Zou, ICML 2022)."""

from robust_ac.mdp import (
    TabularMDP,
    robust_objective,
    robust_q,
    robust_value,
    robust_value_iteration,
    visitation,
)
from robust_ac.policy_io import load_policy
from robust_ac.uncertainty import RContamination

__all__ = ["RContamination", "TabularMDP", "load_policy", "robust_objective", "robust_q",
           "robust_value", "robust_value_iteration", "visitation"]
__version__ = "0.1.0"
