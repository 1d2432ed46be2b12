"""The worst-state memory W (docs/method.md §5): the states nature may send the agent to.

Robust TD's ``V* = smin_σ over W of V(s)`` (with the terminal outcome ⊥, value 0, where the
env can terminate) and the D term's start ``x_0 = argmin_W V`` both come from W. On a
tabular env W can hold every state, which is exactly the paper's Alg. 3; elsewhere it is a
bounded set of states the learner visited (TD chains, resets), re-scored with the current
critic every iteration. W ⊂ S, so the memory is an *optimistic* adversary: ``min_W V`` is an
upper bound on the true worst value.

Keeping rule (``refresh``): of the current members and at most ``capacity`` states drawn
uniformly from those visited since the last refresh (the scoring cost stays that of
``2 capacity`` states however many transitions the TD chains make), keep the
``capacity // 2`` of lowest value and fill the rest with a uniform draw of the others, so
that states whose value rose can leave and new regions enter. The members are kept sorted
by that value, lowest first (``lowest``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from robust_ac.envs.protocol import BatchedEnv, Enumerable


class WorstStateMemory:
    """W: every state of an enumerable env (``capacity=None``), or at most ``capacity``
    visited states."""

    def __init__(self, env: BatchedEnv, capacity: int | None, generator: torch.Generator,
                 initial: Tensor | None = None) -> None:
        self.env, self.generator = env, generator
        self.capacity = capacity
        if capacity is None:
            if not isinstance(env, Enumerable):
                raise ValueError("a memory of every state needs an env that enumerates them")
            self.states = env.all_states()
        else:
            if capacity < 2:
                raise ValueError(f"capacity must be >= 2, got {capacity}")
            self.states = (initial if initial is not None else env.reset(capacity))[:capacity]
        self._visited: list[Tensor] = []

    @property
    def exhaustive(self) -> bool:
        """Whether W is all of S (the exact Alg. 3)."""
        return self.capacity is None

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def add(self, states: Tensor) -> None:
        """Remember visited ``states`` as candidates for the next ``refresh``."""
        if not self.exhaustive:
            self._visited.append(states.detach())

    def refresh(self, value: Callable[[Tensor], Tensor]) -> None:
        """Re-score members and candidates with ``value`` (states -> V(s)) and keep
        ``capacity`` of them by the module's rule."""
        if self.exhaustive or not self._visited:
            return
        assert self.capacity is not None
        visited = torch.cat(self._visited)
        self._visited = []
        if visited.shape[0] > self.capacity:
            draw = torch.randperm(visited.shape[0], generator=self.generator,
                                  device=visited.device)[: self.capacity]
            visited = visited[draw]
        pool = torch.cat([self.states, visited])
        with torch.no_grad():
            V = value(pool)
        order = torch.argsort(V)
        if pool.shape[0] > self.capacity:
            low = self.capacity // 2
            rest = order[low:]
            pick = torch.randperm(rest.shape[0], generator=self.generator,
                                  device=rest.device)[: self.capacity - low]
            order = torch.cat([order[:low], rest[pick]])
            order = order[torch.argsort(V[order])]
        self.states = pool[order]

    def lowest(self, k: int) -> Tensor:
        """The ``k`` members of lowest value at the last ``refresh`` (all of S when
        exhaustive; any ``k`` members before the first refresh)."""
        return self.states if self.exhaustive else self.states[:k]

    def state_dict(self) -> dict[str, Tensor]:
        return {"states": self.states.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.states = state["states"].to(self.states.device)
