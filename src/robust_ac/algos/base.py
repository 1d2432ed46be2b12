"""The interface every training method implements, and the registry the trainer reads."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from robust_ac.mdp import TabularMDP


@dataclass
class RunContext:
    """What the trainer hands every algorithm besides its own config."""

    mdp: TabularMDP
    R: float  # evaluation radius (the algorithm's config says what it trains against)
    sigma: float
    seed: int
    iterations: int
    device: torch.device
    generator: torch.Generator  # the only source of randomness for sampling


class Algorithm(ABC):
    """One training method: ``update`` performs iteration ``t`` and returns its metrics.

    The trainer owns the loop, the exact evaluation, logging and checkpoints; an algorithm
    owns its modules and optimisers and exposes them through ``state_dict``.
    """

    @abstractmethod
    def update(self, t: int) -> dict[str, float]:
        """Run iteration ``t``; return scalar metrics keyed by TensorBoard tag."""

    @abstractmethod
    def policy_matrix(self) -> Tensor:
        """The current policy's full table ``π(a|s)`` (n, A), float64 on the CPU."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training exactly (modules, optimisers)."""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what ``state_dict`` returned."""


AlgorithmFactory = Callable[[RunContext, Any, Any], Algorithm]
ALGORITHMS: dict[str, AlgorithmFactory] = {}


def register(*names: str) -> Callable[[AlgorithmFactory], AlgorithmFactory]:
    """Register a factory ``(ctx, algo_cfg, model_cfg) -> Algorithm`` under ``names``."""

    def deco(factory: AlgorithmFactory) -> AlgorithmFactory:
        for name in names:
            ALGORITHMS[name] = factory
        return factory

    return deco
