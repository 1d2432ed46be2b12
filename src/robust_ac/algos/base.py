"""The interface every training method implements.

An algorithm receives a ``BatchedEnv`` (the model-free methods) or a ``TabularMDP`` (the
exact methods, rpg/srpg/pg, which need the model by definition), its own config and the
model config. It never sees the evaluator: every exact quantity (J, J*, the critic's error
against the true robust Q) is computed by ``robust_ac.evaluation`` from what ``tables``
returns.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

from torch import Tensor

from robust_ac.policies import Policy


class Algorithm(ABC):
    """One training method: ``update`` performs iteration ``t`` and returns its metrics.

    The trainer owns the loop, the evaluation, logging and checkpoints; an algorithm owns
    its modules and optimisers and exposes them through ``state_dict``. ``policy`` is the
    trained policy, a module over the env's observations.
    """

    policy: Policy

    @abstractmethod
    def update(self, t: int) -> dict[str, float]:
        """Run iteration ``t``; return scalar metrics keyed by TensorBoard tag."""

    def tables(self) -> dict[str, Tensor]:
        """Tables over the states of a tabular env, for the exact evaluator (optional):
        ``policy`` π (n, A); where the method has them, ``critic`` Q_t with
        ``critic_policy`` the π_t it was fitted for, ``adversary`` ν (n, n). All float64 on
        the CPU; empty where the env has no state table."""
        return {}

    def worst_states(self) -> Tensor | None:
        """The states the method keeps as nature's candidates (its worst-state memory), for
        the Monte-Carlo evaluator; None where it keeps none."""
        return None

    def env_steps(self) -> int | None:
        """Env transitions simulated for training so far, where the method counts them."""
        return None

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training exactly (modules, optimisers)."""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what ``state_dict`` returned."""

    def policy_matrix(self) -> Tensor:
        """The current policy's table ``π(a|s)`` (n, A), float64 on the CPU (tabular envs)."""
        table = self.tables().get("policy")
        if table is None:
            raise ValueError("this run's env has no state table: there is no policy matrix")
        return table
