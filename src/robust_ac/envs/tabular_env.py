"""A ``gymnasium.Env`` that samples from a ``TabularMDP``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from robust_ac.mdp import TabularMDP


class TabularEnv(gym.Env[np.int64, np.int64]):
    """Samples ``s0 ~ rho``, ``s' ~ P(.|s, a)`` (terminating with the missing row mass).

    Observations are state indices (``Discrete(n)``), rewards the model's ``r(s, a)``.
    ``max_episode_steps`` truncates (it does not terminate).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, mdp: TabularMDP, max_episode_steps: int | None = None) -> None:
        self.mdp = mdp
        self.observation_space = gym.spaces.Discrete(mdp.n_states)
        self.action_space = gym.spaces.Discrete(mdp.n_actions)
        P = mdp.P.numpy()
        # outcome n is the terminal outcome
        self._outcomes = np.concatenate([P, 1.0 - P.sum(-1, keepdims=True)], axis=-1).clip(0)
        self._rho = mdp.rho.numpy()
        self._r = mdp.r.numpy()
        self.max_episode_steps = max_episode_steps
        self._state = 0
        self._t = 0

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.int64, dict[str, Any]]:
        super().reset(seed=seed)
        self._state = int(self.np_random.choice(self.mdp.n_states, p=self._rho))
        self._t = 0
        return np.int64(self._state), {}

    def step(self, action: np.int64) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        a = int(action)
        if not self.action_space.contains(a):
            raise ValueError(f"action {action} is not in {self.action_space}")
        reward = float(self._r[self._state, a])
        probs = self._outcomes[self._state, a]
        outcome = int(self.np_random.choice(len(probs), p=probs / probs.sum()))
        terminated = outcome == self.mdp.n_states
        if not terminated:
            self._state = outcome
        self._t += 1
        truncated = self.max_episode_steps is not None and self._t >= self.max_episode_steps
        return np.int64(self._state), reward, terminated, truncated, {}
