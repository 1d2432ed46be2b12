"""A held-out suite: small gymnasium envs that no config of the project names.

They are written the way docs/guides/custom_env.md asks a user's env to be written for the
slow path (``env=gym`` for Discrete actions, ``env=gym_box`` for Box actions): plain
``gymnasium.Env`` classes whose whole dynamic state is the float64 ndarray
``self.state`` (set by ``reset``, read and written by ``step``), with ``_get_obs()`` the
observation of ``self.state``, any randomness of ``step`` drawn from ``self.np_random``,
and the time limit given to ``gymnasium.register``. Importing the module registers them:

    PYTHONPATH=tests python train.py env=gym env.name=heldout_envs:heldout/PointLine-v0 algo=ppo

What each varies (actions; termination; reward sign; sparse or dense; observation scale):

| id | actions | terminates | reward | obs scale |
|---|---|---|---|---|
| heldout/PointLine-v0 | Discrete(3) | no (200 steps) | -x², dense, negative | ~1 |
| heldout/Thermostat-v0 | Discrete(5) | no (100) | 1 - |T-20|/5, dense, mostly positive | ~20 |
| heldout/SparseChain-v0 | Discrete(2) | yes, at the goal (60) | +1 at the goal, sparse | ~10 |
| heldout/Altitude-v0 | Discrete(3) | yes, out of [0, 4000] (100) | -((h-2000)/1000)², dense | 1e3 |
| heldout/GridGoal-v0 | Discrete(4) | yes, at the goal (50) | -0.1 a step, +10 at the goal | ~5 |
| heldout/Reach2D-v0 | Box(2) | yes, within 0.05 (50) | -distance, dense, negative | ~1 |
| heldout/Balance1D-v0 | Box(1) | yes, when |x| > 1 (100) | +1 a step (survival) | ~1 |
| heldout/LQR1D-v0 | Box(1) | no (100) | -(x² + 0.1u²), dense, negative | ~1 |
| heldout/BoxSparse-v0 | Box(2) | no (50) | +1 within 0.2 of the target, sparse | ~1 |
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

F32 = np.float32


class _Base(gym.Env):
    """What every env of the suite shares: the state is ``self.state`` (float64 ndarray),
    the observation ``_get_obs()`` of it (float32)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    state: np.ndarray

    def _get_obs(self) -> np.ndarray:
        return np.asarray(self.state, dtype=F32)

    def _start(self) -> np.ndarray:
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.state = np.asarray(self._start(), dtype=np.float64)
        return self._get_obs(), {}


class PointLine(_Base):
    """A point on a line: obs x, pushes -1/0/+1 move it by 0.1 (plus N(0, 0.01²) noise),
    reward -x², no termination. x starts uniform on [-1, 1] and is clipped to [-5, 5]."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5.0, 5.0, (1,), F32)
        self.action_space = spaces.Discrete(3)

    def _start(self) -> np.ndarray:
        return self.np_random.uniform(-1.0, 1.0, size=1)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        x = self.state[0] + 0.1 * (int(action) - 1) + 0.01 * self.np_random.standard_normal()
        self.state = np.array([np.clip(x, -5.0, 5.0)])
        return self._get_obs(), float(-self.state[0] ** 2), False, False, {}


class Thermostat(_Base):
    """A room at temperature T (outside 5 °C): heater levels 0..4 add 0..4 × 1.2 °C a step,
    the room loses 10% of its excess over outside; reward 1 - |T - 20|/5."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-50.0, 100.0, (1,), F32)
        self.action_space = spaces.Discrete(5)

    def _start(self) -> np.ndarray:
        return self.np_random.uniform(5.0, 30.0, size=1)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        T = self.state[0]
        T = T - 0.1 * (T - 5.0) + 1.2 * int(action) + 0.2 * self.np_random.standard_normal()
        self.state = np.array([np.clip(T, -50.0, 100.0)])
        return self._get_obs(), float(1.0 - abs(self.state[0] - 20.0) / 5.0), False, False, {}


class SparseChain(_Base):
    """Positions 0..10 on a chain (stored as a float): left/right, the move fails w.p. 0.1;
    reward +1 and termination on reaching 10, else 0. Starts at 0..2."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 10.0, (1,), F32)
        self.action_space = spaces.Discrete(2)

    def _start(self) -> np.ndarray:
        return np.array([float(self.np_random.integers(0, 3))])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        x = self.state[0]
        if self.np_random.random() > 0.1:
            x = x + (1.0 if int(action) == 1 else -1.0)
        self.state = np.array([float(np.clip(x, 0.0, 10.0))])
        done = bool(self.state[0] >= 10.0)
        return self._get_obs(), 1.0 if done else 0.0, done, False, {}


class Altitude(_Base):
    """A balloon: altitude h (metres) and climb rate v; burner off/idle/on changes v by
    -5/0/+5 m/s a step, plus N(0, 1) gusts; reward -((h - 2000)/1000)²; it ends below 0 or
    above 4000 m. Starts at h uniform on [1000, 3000], v = 0. The observation is (h, v)."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(np.array([-1e4, -1e3], F32),
                                            np.array([1e4, 1e3], F32), dtype=F32)
        self.action_space = spaces.Discrete(3)

    def _start(self) -> np.ndarray:
        return np.array([self.np_random.uniform(1000.0, 3000.0), 0.0])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        h, v = self.state
        v = float(np.clip(0.9 * v + 5.0 * (int(action) - 1)
                          + self.np_random.standard_normal(), -200.0, 200.0))
        h = h + v
        self.state = np.array([h, v])
        done = bool(h < 0.0 or h > 4000.0)
        return self._get_obs(), float(-((h - 2000.0) / 1000.0) ** 2), done, False, {}


class GridGoal(_Base):
    """A 5×5 grid (the cell stored as two floats): up/down/left/right; -0.1 a step, +10 and
    termination at the corner (4, 4). Starts in a random cell of the first row."""

    MOVES = np.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 0.0]])

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 4.0, (2,), F32)
        self.action_space = spaces.Discrete(4)

    def _start(self) -> np.ndarray:
        return np.array([float(self.np_random.integers(0, 5)), 0.0])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.state = np.clip(self.state + self.MOVES[int(action)], 0.0, 4.0)
        done = bool(self.state[0] == 4.0 and self.state[1] == 4.0)
        return self._get_obs(), 10.0 if done else -0.1, done, False, {}


class Reach2D(_Base):
    """A point p reaching a target g in the unit square: the action (clipped to [-1, 1]²)
    moves p by 0.1 × action; reward -|p - g|; it ends within 0.05 of g. Obs (p, g)."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-2.0, 2.0, (4,), F32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), F32)

    def _start(self) -> np.ndarray:
        return self.np_random.uniform(-1.0, 1.0, size=4)

    def _move(self, action: Any) -> float:
        """Move p by 0.1 × the clipped action; the distance to the target after the move."""
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        p = np.clip(self.state[:2] + 0.1 * u, -2.0, 2.0)
        self.state = np.concatenate([p, self.state[2:]])
        return float(np.linalg.norm(p - self.state[2:]))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        dist = self._move(action)
        return self._get_obs(), -dist, dist < 0.05, False, {}


class Balance1D(_Base):
    """An unstable point x' = 1.1x + 0.1u + N(0, 0.01²) (u clipped to [-1, 1]): +1 a step
    until |x| > 1, which ends the episode. Starts uniform on [-0.3, 0.3]."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5.0, 5.0, (1,), F32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), F32)

    def _start(self) -> np.ndarray:
        return self.np_random.uniform(-0.3, 0.3, size=1)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        x = 1.1 * self.state[0] + 0.1 * u + 0.01 * self.np_random.standard_normal()
        self.state = np.array([float(np.clip(x, -5.0, 5.0))])
        return self._get_obs(), 1.0, bool(abs(x) > 1.0), False, {}


class LQR1D(_Base):
    """x' = x + 0.1u (u clipped to [-2, 2]), reward -(x² + 0.1u²), no termination; x starts
    uniform on [-1, 1] and is clipped to [-5, 5]."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5.0, 5.0, (1,), F32)
        self.action_space = spaces.Box(-2.0, 2.0, (1,), F32)

    def _start(self) -> np.ndarray:
        return self.np_random.uniform(-1.0, 1.0, size=1)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -2.0, 2.0))
        x = self.state[0]
        reward = -(x**2 + 0.1 * u**2)
        self.state = np.array([float(np.clip(x + 0.1 * u, -5.0, 5.0))])
        return self._get_obs(), float(reward), False, False, {}


class BoxSparse(Reach2D):
    """Reach2D's dynamics with a sparse reward: +1 a step while within 0.2 of the target,
    else 0; no termination. Obs (p, g)."""

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        near = self._move(action) < 0.2
        return self._get_obs(), 1.0 if near else 0.0, False, False, {}


# id -> (class, max_episode_steps, the env config that runs it: gym or gym_box)
SUITE: dict[str, tuple[type[_Base], int, str]] = {
    "heldout/PointLine-v0": (PointLine, 200, "gym"),
    "heldout/Thermostat-v0": (Thermostat, 100, "gym"),
    "heldout/SparseChain-v0": (SparseChain, 60, "gym"),
    "heldout/Altitude-v0": (Altitude, 100, "gym"),
    "heldout/GridGoal-v0": (GridGoal, 50, "gym"),
    "heldout/Reach2D-v0": (Reach2D, 50, "gym_box"),
    "heldout/Balance1D-v0": (Balance1D, 100, "gym_box"),
    "heldout/LQR1D-v0": (LQR1D, 100, "gym_box"),
    "heldout/BoxSparse-v0": (BoxSparse, 50, "gym_box"),
}

for _id, (_cls, _steps, _) in SUITE.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_cls, max_episode_steps=_steps)
