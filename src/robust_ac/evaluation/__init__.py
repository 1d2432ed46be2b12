"""Scoring policies: exactly on a tabular model, by Monte Carlo on any env (docs/method.md §5)."""

from robust_ac.evaluation.exact import Evaluator
from robust_ac.evaluation.monte_carlo import (
    MCResult,
    MonteCarloEvaluator,
    common_worst_case,
    contaminated_value,
    mc_worst_case,
    nominal_returns,
    visited_states,
)

__all__ = ["Evaluator", "MCResult", "MonteCarloEvaluator", "common_worst_case",
           "contaminated_value", "mc_worst_case", "nominal_returns", "visited_states"]
