"""A tiny toy-text-style gymnasium env with a tabular model, registered at import.

``TinyToyText-v0`` is a 3-state chain with 2 actions in gymnasium's toy-text format
(``unwrapped.P[s][a] = [(prob, next_state, reward, terminated), ...]``): ``python train.py
env=gym env.name=tests.tiny_toy_text:TinyToyText-v0`` makes gymnasium import this module.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

ENV_ID = "TinyToyText-v0"


class TinyToyText(gym.Env[int, int]):
    """States 0, 1, 2; action 1 moves right (slips back with probability 0.2), action 0
    stays. Moving right from state 2 ends the episode with reward 1; every other step costs
    0.1 with action 1 and nothing with action 0."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Discrete(3)
        self.action_space = gym.spaces.Discrete(2)
        self.P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {
            s: {0: [(1.0, s, 0.0, False)],
                1: [(0.8, s + 1, -0.1, False), (0.2, max(s - 1, 0), -0.1, False)]
                if s < 2 else [(0.8, 2, 1.0, True), (0.2, 1, 0.0, False)]}
            for s in range(3)}
        self.initial_state_distrib = np.array([1.0, 0.0, 0.0])
        self.s = 0

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.s = 0
        return self.s, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        outcomes = self.P[self.s][int(action)]
        i = int(self.np_random.choice(len(outcomes), p=[o[0] for o in outcomes]))
        _, self.s, reward, terminated = outcomes[i]
        return self.s, reward, terminated, False, {}


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=TinyToyText)
