"""Any gymnasium env whose state can be put back, as a ``BatchedEnv`` (the slow path).

``GymBatchedEnv`` steps copies one at a time through a real gymnasium env: it puts the env
in the state of a row, steps, and reads the state back. How a state is read and put is a
small strategy chosen at construction: for classic-control style envs, whose whole dynamic
state is the ``unwrapped.state`` attribute, ``ClassicState``; for gymnasium's MuJoCo envs
(``gymnasium.envs.mujoco.MujocoEnv``, the optional extra ``[mujoco]``),
``robust_ac.envs.mujoco_state.MujocoState`` (``qpos`` then ``qvel``). For the four
classic-control envs ``robust_ac.envs.classic`` has fast batched versions with the same
states, which this adapter reproduces transition by transition.
"""

from __future__ import annotations

import sys
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from robust_ac.envs.physical import finish_step
from robust_ac.envs.protocol import Transition
from robust_ac.envs.restore import RestoreError

# Envs whose episodes never end in a terminal state (can_terminate=False is then exact);
# any other env is assumed terminable, the safe choice (it only adds ⊥ to nature's choices).
KNOWN_NON_TERMINATING = frozenset({"Pendulum-v1"})


def _flatten(state: Any) -> np.ndarray:
    """A state (array, tuple of numbers, number) as a flat float64 vector."""
    return np.asarray(state, dtype=np.float64).reshape(-1)


class StateAccess(Protocol):
    """How the adapter reads an unwrapped env's state as a flat float64 row and puts it back
    (``width``: the row's length, the clock column not included)."""

    width: int

    def read(self, env: Any) -> np.ndarray: ...

    def put(self, env: Any, row: np.ndarray) -> None: ...


class ClassicState:
    """The ``unwrapped.state`` attribute (classic-control style). A row is put back as the
    env's reset state was typed: an ndarray of the same shape (a floating dtype is widened to
    float64, so that a row is not rounded: Acrobot's reset state is float32 but its stepped
    states are float64), or a tuple/list/number like it. Construction checks that setting
    ``state`` to another value reads back that value (else ``RestoreError``)."""

    def __init__(self, name: str, env: Any) -> None:
        env.reset(seed=0)
        what = ("env {!r} cannot be restored to a given state: its unwrapped env has no "
                "settable `state` attribute (classic-control style)")
        template = getattr(env, "state", None)
        if template is None:
            raise RestoreError(what.format(name))
        self.template = template
        try:
            probe = _flatten(template) + 1.0
            self.put(env, probe)
            ok = np.array_equal(_flatten(env.state), probe)
        except (AttributeError, TypeError, ValueError) as err:
            raise RestoreError(what.format(name) + f" ({type(err).__name__}: {err})"
                               ) from err
        if not ok:
            raise RestoreError(f"env {name!r} cannot be restored to a given state: "
                               "setting its unwrapped `state` does not change the env "
                               "(the value read back differs)")
        env.reset(seed=0)
        self.width = _flatten(template).shape[0]

    def read(self, env: Any) -> np.ndarray:
        return _flatten(env.state)

    def put(self, env: Any, row: np.ndarray) -> None:
        template = self.template
        if isinstance(template, np.ndarray):
            dtype = np.float64 if np.issubdtype(template.dtype, np.floating) else template.dtype
            env.state = np.asarray(row, dtype=dtype).reshape(template.shape)
        elif isinstance(template, tuple | list):
            env.state = type(template)(row.tolist())
        else:
            env.state = type(template)(row[0])


def is_mujoco(env: Any) -> bool:
    """Whether ``env`` (unwrapped) is one of gymnasium's MuJoCo envs (checked without
    importing ``mujoco``: a MuJoCo env has already imported gymnasium's module)."""
    module = sys.modules.get("gymnasium.envs.mujoco.mujoco_env")
    return module is not None and isinstance(env, module.MujocoEnv)


def state_access(name: str, env: Any) -> StateAccess:
    """The state strategy of an unwrapped env: MuJoCo's qpos/qvel, else ``state``."""
    if is_mujoco(env):
        from robust_ac.envs.mujoco_state import MujocoState

        return MujocoState(name, env)
    return ClassicState(name, env)


class GymBatchedEnv:
    """A ``BatchedEnv`` over one gymnasium env id, stepped row by row.

    A state row is the env's state as a float64 vector (``ClassicState``: the flattened
    ``unwrapped.state``; ``MujocoState``: ``qpos`` then ``qvel``) followed by the clock, the
    steps elapsed in the episode; the time limit is ``env.spec.max_episode_steps`` (None:
    episodes are never truncated).

    The pool holds two unwrapped envs: one steps (every step sets its state first, so one env
    serves every row; after a termination it is reset, which clears per-episode bookkeeping
    such as CartPole's ``steps_beyond_terminated``), one is the scratch env of ``reset`` and
    ``observe``. ``reset`` resets the scratch env with seeds drawn from ``generator``.
    ``observe`` returns the env's own ``_get_obs()`` / ``_get_ob()`` of the state where the
    env has one (classic control casts it to float32: the float64 result is that rounding),
    else the state itself (CartPole, MountainCar: their observation is the state; ``obs_dim``
    is then the state's width).

    ``kwargs`` go to ``gymnasium.make`` (e.g. ``g=9.81`` for Pendulum, ``max_episode_steps``);
    ``env_id`` may be ``"module:EnvId"`` (gymnasium imports the module first).
    ``can_terminate`` defaults to False only for ids in ``KNOWN_NON_TERMINATING``.
    """

    def __init__(self, env_id: str, gamma: float = 0.99,
                 generator: torch.Generator | None = None, device: Any = "cpu", *,
                 can_terminate: bool | None = None, **kwargs: Any) -> None:
        self.name = env_id
        self.gamma = float(gamma)
        self.device = torch.device(device)
        self.generator = generator if generator is not None else torch.Generator(self.device)
        self._kwargs = kwargs
        wrapped = self._make()
        spec = wrapped.spec
        self.env_id = spec.id if spec is not None else env_id.split(":")[-1]
        self.max_episode_steps: int | None = spec.max_episode_steps if spec is not None else None
        self.observation_space: gym.Space = wrapped.observation_space
        self.action_space: gym.Space = wrapped.action_space
        self.can_terminate = (self.env_id not in KNOWN_NON_TERMINATING
                              if can_terminate is None else bool(can_terminate))
        self._env = wrapped.unwrapped
        self._access = state_access(self.name, self._env)
        self.state_dim = self._access.width
        self._scratch = self._make().unwrapped
        self._scratch.reset(seed=0)
        self._dirty = False  # the stepping env's last step terminated
        self._get_obs = next((name for name in ("_get_obs", "_get_ob")
                              if callable(getattr(self._env, name, None))), None)
        self.obs_dim = (self.state_dim if self._get_obs is None
                        else int(gym.spaces.flatdim(self.observation_space)))

    def _make(self) -> Any:
        """A fresh ``gymnasium.make(self.name, **kwargs)`` (unknown ids raise ValueError)."""
        try:
            return gym.make(self.name, **self._kwargs)
        except (gym.error.Error, ModuleNotFoundError) as err:
            raise ValueError(f"unknown gymnasium env id {self.name!r}: {err}") from err

    def _put(self, env: Any, row: np.ndarray) -> None:
        """Put ``env`` in the physical state ``row``."""
        self._access.put(env, row)

    def _action(self, action: np.ndarray) -> Any:
        """One row of actions as the env takes it (an int, or a float64 array of the
        action space's shape: not rounded to the space's float32)."""
        if isinstance(self.action_space, gym.spaces.Discrete):
            return int(action)
        if isinstance(self.action_space, gym.spaces.Box):
            return np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        return action

    def reset(self, size: int) -> Tensor:
        """``size`` initial states: the env's own reset, seeded from ``self.generator``."""
        seeds = torch.randint(0, 2**31 - 1, (size,), generator=self.generator,
                              device=self.device).tolist()
        rows = np.zeros((size, self.state_dim + 1))
        for i, seed in enumerate(seeds):
            self._scratch.reset(seed=seed)
            rows[i, :-1] = self._access.read(self._scratch)
        return torch.as_tensor(rows, device=self.device)

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        """One step of every copy, row by row through the env (see ``BatchedEnv.step``)."""
        phys = states[:, :-1].detach().cpu().numpy()
        acts = actions.detach().cpu().numpy()
        size = phys.shape[0]
        final = np.zeros((size, self.state_dim + 1))
        rewards = np.zeros(size)
        terminated = np.zeros(size, dtype=bool)
        truncated = np.zeros(size, dtype=bool)
        env = self._env
        for i in range(size):
            if self._dirty:
                env.reset()
            self._put(env, phys[i])
            _, reward, term, trunc, _ = env.step(self._action(acts[i]))
            final[i, :-1] = self._access.read(env)
            rewards[i], terminated[i], truncated[i] = float(reward), bool(term), bool(trunc)
            self._dirty = bool(term)
        final[:, -1] = states[:, -1].detach().cpu().numpy() + 1.0

        def tensor(x: np.ndarray) -> Tensor:
            return torch.as_tensor(x, device=self.device)

        return finish_step(tensor(final), tensor(rewards), tensor(terminated),
                           self.max_episode_steps, self.reset, truncated=tensor(truncated))

    def observe(self, states: Tensor) -> Tensor:
        """The env's observation of each state (float64 ``(B, obs_dim)``; see the class)."""
        phys = states[:, :-1].detach().cpu().numpy()
        out = np.zeros((phys.shape[0], self.obs_dim))
        for i, row in enumerate(phys):
            if self._get_obs is None:
                out[i] = row
            else:
                self._put(self._scratch, row)
                out[i] = _flatten(getattr(self._scratch, self._get_obs)())
        return torch.as_tensor(out, device=self.device)

    def close(self) -> None:
        """Close the pooled envs."""
        self._env.close()
        self._scratch.close()

    def __repr__(self) -> str:
        return f"GymBatchedEnv({self.name}, max_episode_steps={self.max_episode_steps})"


__all__ = ["KNOWN_NON_TERMINATING", "ClassicState", "GymBatchedEnv", "RestoreError", "StateAccess",
           "is_mujoco", "state_access"]
