"""Scoring policies: exactly on a tabular model, by Monte Carlo on any env (DESIGN.md §5)."""

from robust_ac.evaluation.exact import Evaluator

__all__ = ["Evaluator"]
