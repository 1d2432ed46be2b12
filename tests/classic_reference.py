"""Gymnasium's classic-control envs as the reference of the batched ports: its step from a
given state, the batched envs built seeded, and state sets near the termination bounds (where a
wrong comparison or a wrong order of updates shows). Shared by the classic-env tests."""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.protocol import BatchedEnv

IDS = ["CartPole-v1", "Acrobot-v1", "MountainCar-v0", "Pendulum-v1"]
TOL = {"rtol": 1e-11, "atol": 1e-12}  # numpy's and torch's sin/cos differ in the last bits


def make(env_id: str, seed: int = 0, **kw: object) -> BatchedEnv:
    """The batched env ``env_id`` with a seeded generator."""
    return CLASSIC[env_id](generator=torch.Generator().manual_seed(seed), **kw)


def gym_env(env_id: str) -> gym.Env:
    """Gymnasium's unwrapped env ``env_id``, reset once."""
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    return env


def gym_step(env: gym.Env, row: np.ndarray, action: Tensor) -> tuple[np.ndarray, float, bool]:
    """Gymnasium's step from the physical state ``row``: successor, reward, terminated."""
    env.state = np.array(row, dtype=np.float64)
    if hasattr(env, "steps_beyond_terminated"):
        env.steps_beyond_terminated = None  # CartPole: a fresh step, not one after the end
    a = action.numpy().astype(np.float64) if action.dim() else int(action)
    _, reward, terminated, _, _ = env.step(a)
    return np.asarray(env.state, dtype=np.float64), float(reward), bool(terminated)


def gym_reference(env_id: str, states: Tensor, actions: Tensor
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gymnasium's successors (B, d), rewards (B,) and terminations (B,)."""
    env = gym_env(env_id)
    d = states.shape[1] - 1
    out = [gym_step(env, states[i, :d].numpy(), actions[i]) for i in range(states.shape[0])]
    nxt = np.stack([o[0] for o in out])
    return nxt, np.array([o[1] for o in out]), np.array([o[2] for o in out])


def with_clock(phys: Tensor, clock: float = 0.0) -> Tensor:
    """Rows ``phys`` with the clock column appended."""
    return torch.cat([phys, torch.full((phys.shape[0], 1), clock, dtype=torch.float64)], 1)


def uniform(rng: np.random.Generator, n: int, *bounds: tuple[float, float]) -> Tensor:
    """``n`` rows, column j uniform on ``bounds[j]``."""
    lo, hi = np.array(bounds, dtype=np.float64).T
    return torch.as_tensor(rng.uniform(lo, hi, size=(n, len(bounds))))


# ---------------------------------------------------------------- state sets near the bounds
def cartpole_states(rng: np.random.Generator, n: int) -> Tensor:
    """Random states, states near x = ±2.4 and θ = ±12°, and exactly on the bounds."""
    thr = 12 * 2 * math.pi / 360
    wide = uniform(rng, n, (-2.4, 2.4), (-3, 3), (-0.25, 0.25), (-3, 3))
    sign = torch.as_tensor(rng.choice([-1.0, 1.0], size=(n, 2)))
    near_x = uniform(rng, n, (2.35, 2.45), (-0.5, 0.5), (-0.1, 0.1), (-1, 1))
    near_x[:, 0] *= sign[:, 0]
    near_t = uniform(rng, n, (-1, 1), (-1, 1), (thr - 0.01, thr + 0.01), (-0.5, 0.5))
    near_t[:, 2] *= sign[:, 1]
    on = torch.tensor([[2.4, 0.0, 0.0, 0.0], [-2.4, 0.0, 0.0, 0.0],
                       [0.0, 0.0, thr, 0.0], [0.0, 0.0, -thr, 0.0]], dtype=torch.float64)
    return torch.cat([wide, near_x, near_t, on])


def acrobot_states(rng: np.random.Generator, n: int) -> Tensor:
    """Random states (velocities up to and beyond the bounds) and states whose tip is near the
    goal height 1 with small velocities."""
    wide = uniform(rng, n, (-math.pi, math.pi), (-math.pi, math.pi), (-4 * math.pi, 4 * math.pi),
                   (-9 * math.pi, 9 * math.pi))
    t1 = rng.uniform(-math.pi, math.pi, size=4 * n)
    c = -rng.uniform(0.95, 1.05, size=4 * n) - np.cos(t1)
    ok = np.abs(c) <= 1
    t1, c = t1[ok][:n], c[ok][:n]
    t12 = np.arccos(c) * rng.choice([-1.0, 1.0], size=c.shape)
    near = np.stack([t1, t12 - t1, *rng.uniform(-0.3, 0.3, size=(2, len(t1)))], 1)
    return torch.cat([wide, torch.as_tensor(near)])


def mountaincar_states(rng: np.random.Generator, n: int) -> Tensor:
    """Random states, states near the goal 0.5 and near (and on) the left wall -1.2."""
    wide = uniform(rng, n, (-1.2, 0.6), (-0.07, 0.07))
    goal = uniform(rng, n, (0.45, 0.55), (-0.01, 0.01))
    wall = uniform(rng, n, (-1.2, -1.15), (-0.07, 0.01))
    on = torch.tensor([[-1.2, -0.01], [-1.2, 0.0], [0.5, 0.0], [0.49, 0.01]],
                      dtype=torch.float64)
    return torch.cat([wide, goal, wall, on])


def pendulum_states(rng: np.random.Generator, n: int) -> Tensor:
    """Random states with θ beyond [-π, π] (gymnasium does not normalise it) and θdot up to
    and beyond the speed limit 8."""
    return uniform(rng, 2 * n, (-3 * math.pi, 3 * math.pi), (-9, 9))


STATES: dict[str, Callable[[np.random.Generator, int], Tensor]] = {
    "CartPole-v1": cartpole_states, "Acrobot-v1": acrobot_states,
    "MountainCar-v0": mountaincar_states, "Pendulum-v1": pendulum_states}
SIZES = {"CartPole-v1": 1500, "Acrobot-v1": 800, "MountainCar-v0": 1500, "Pendulum-v1": 1500}


def random_actions(env: BatchedEnv, rng: np.random.Generator, n: int) -> Tensor:
    """``n`` actions: indices for Discrete, torques in [-3, 3] (beyond the clip) for Box."""
    if isinstance(env.action_space, gym.spaces.Discrete):
        return torch.as_tensor(rng.integers(env.action_space.n, size=n))
    return torch.as_tensor(rng.uniform(-3, 3, size=(n, 1)))
