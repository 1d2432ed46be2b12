"""Uncertainty sets: where nature's choices around the nominal model live.

Each set is a small module of this package with the same interface:

- its exact support on a finite model: ``support(P, V)``, nature's worst expected next value
  for every ``(s, a)`` of a tabular model ``P`` (shape ``(n, A, n)``);
- its sample estimate: the worst value over the states at hand (``worst_value``, hard or
  smoothed by ``sigma``; ``worst_state``; the weights of the worst case for gradients), which
  the model-free learners and the Monte Carlo evaluators use where ``P`` is unknown;
- what it needs from the env: for the R-contamination set, only ``can_terminate`` (whether
  the absorbing terminal outcome, value 0, is among nature's choices).

``r_contamination``: the R-contamination set ``{(1-R) p + R q}`` (docs/method.md §1).
"""

from robust_ac.uncertainty.r_contamination import (
    RContamination,
    check_sigma,
    min_weights,
    soft_min,
    worst_choice,
)

__all__ = ["RContamination", "check_sigma", "min_weights", "soft_min", "worst_choice"]
