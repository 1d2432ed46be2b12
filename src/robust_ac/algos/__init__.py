"""Training methods. Importing this package registers every algorithm in ``ALGORITHMS``."""

from robust_ac.algos import (
    actor_critic,  # noqa: F401  (registers robust_ac, ac, srac)
    rarl,  # noqa: F401  (registers rarl)
    rpg,  # noqa: F401  (registers rpg, srpg, pg)
)
from robust_ac.algos.base import ALGORITHMS, Algorithm, RunContext, register

__all__ = ["ALGORITHMS", "Algorithm", "RunContext", "register"]
