"""A ring buffer of nominal transitions for robust TD with experience replay (docs/method.md §4).

Robust TD evaluates a fixed policy π: its target ``r + γ(1-R) Q(s', a') + γR V*`` draws
``a' ~ π(.|s')`` afresh, so a stored ``(s, a, r, s', terminated)`` from an older policy is
still a sample of the nominal kernel at ``(s, a)`` and the fixed point is still ``Q^π`` on
the pairs the buffer covers. What replay changes is only which pairs each update fits (the
last ``capacity`` transitions of the chains instead of the current batch), as in DQN/SAC.
"""

from __future__ import annotations

import torch
from torch import Tensor

FIELDS = ("states", "actions", "rewards", "next_states", "terminated")


class ReplayBuffer:
    """The last ``capacity`` transitions, stored as tensors of any trailing shape."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.data: dict[str, Tensor] = {}
        self.size = 0
        self.cursor = 0  # where the next transition is written

    def __len__(self) -> int:
        return self.size

    def add(self, states: Tensor, actions: Tensor, rewards: Tensor, next_states: Tensor,
            terminated: Tensor) -> None:
        """Append a batch of transitions (the oldest are overwritten once full)."""
        batch = dict(zip(FIELDS, (states, actions, rewards, next_states, terminated),
                         strict=True))
        n = states.shape[0]
        if n > self.capacity:  # only the newest fit
            batch = {k: v[-self.capacity:] for k, v in batch.items()}
            n = self.capacity
        if not self.data:
            self.data = {k: torch.empty((self.capacity, *v.shape[1:]), dtype=v.dtype,
                                        device=v.device) for k, v in batch.items()}
        rows = (self.cursor + torch.arange(n, device=states.device)) % self.capacity
        for k, v in batch.items():
            self.data[k][rows] = v.detach()
        self.cursor = (self.cursor + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, generator: torch.Generator) -> tuple[Tensor, ...]:
        """``n`` transitions drawn uniformly with replacement, in ``FIELDS`` order."""
        if self.size == 0:
            raise ValueError("the replay buffer is empty")
        device = self.data["states"].device
        rows = torch.randint(self.size, (n,), generator=generator, device=device)
        return tuple(self.data[k][rows] for k in FIELDS)

    def state_dict(self) -> dict[str, object]:
        return {"data": {k: v[: self.size].clone() for k, v in self.data.items()},
                "size": self.size, "cursor": self.cursor}

    def load_state_dict(self, state: dict[str, object]) -> None:
        data = state["data"]
        assert isinstance(data, dict)
        size, cursor = int(state["size"]), int(state["cursor"])  # type: ignore[call-overload]
        if size > self.capacity:
            raise ValueError(f"saved replay buffer holds {size} transitions, "
                             f"capacity is {self.capacity}")
        self.data = {}
        if data:
            self.data = {k: torch.empty((self.capacity, *v.shape[1:]), dtype=v.dtype,
                                        device=v.device) for k, v in data.items()}
            for k, v in data.items():
                self.data[k][: v.shape[0]] = v
        self.size, self.cursor = size, cursor
