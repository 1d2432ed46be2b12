"""GymBatchedEnv (any restorable gymnasium id, stepped row by row) against the batched
classic-control envs, and its refusals."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import Tensor

from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.gym_adapter import GymBatchedEnv, RestoreError
from robust_ac.envs.protocol import BatchedEnv

IDS = ["CartPole-v1", "Pendulum-v1", "Acrobot-v1", "MountainCar-v0"]
TOL = {"rtol": 1e-12, "atol": 1e-13}


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield


# ---------------------------------------------------------------- small envs of our own
class Drift(gym.Env):
    """A restorable 1-d env: x moves by a - 1, terminates beyond |x| > 3, no time limit."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1, 1, size=(1,))
        return self.state.copy(), {}

    def step(self, action: int) -> Any:
        self.state = self.state + (action - 1)
        terminated = bool(abs(self.state[0]) > 3)
        return self.state.copy(), -abs(float(self.state[0])), terminated, False, {}


class ReadOnlyState(Drift):
    """``state`` is a property without setter."""

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        gym.Env.reset(self, seed=seed)
        self._x = self.np_random.uniform(-1, 1, size=(1,))
        return self._x.copy(), {}

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()


class IgnoredState(ReadOnlyState):
    """``state`` can be assigned, but the assignment is ignored."""

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    @state.setter
    def state(self, value: np.ndarray) -> None:
        pass


for _name, _cls in [("Drift", Drift), ("ReadOnlyState", ReadOnlyState),
                    ("IgnoredState", IgnoredState)]:
    if f"RobustAcTest/{_name}-v0" not in gym.registry:
        gym.register(id=f"RobustAcTest/{_name}-v0", entry_point=_cls)


# ---------------------------------------------------------------- helpers
def rows(env_id: str, n: int, rng: np.random.Generator) -> Tensor:
    """``n`` states of ``env_id`` (wide ranges, many ending), clocks in [0, limit)."""
    bounds = {"CartPole-v1": [(-2.45, 2.45), (-2, 2), (-0.22, 0.22), (-2, 2)],
              "Pendulum-v1": [(-7, 7), (-9, 9)],
              "Acrobot-v1": [(-math.pi, math.pi)] * 2 + [(-13, 13), (-29, 29)],
              "MountainCar-v0": [(-1.2, 0.6), (-0.07, 0.07)]}[env_id]
    lo, hi = np.array(bounds).T
    phys = rng.uniform(lo, hi, size=(n, len(bounds)))
    limit = gym.spec(env_id).max_episode_steps
    clock = rng.integers(limit - 3, limit, size=(n, 1))  # some reach the time limit
    return torch.as_tensor(np.concatenate([phys, clock], 1), dtype=torch.float64)


def actions_for(env: BatchedEnv, n: int, rng: np.random.Generator) -> Tensor:
    """Random actions (torques beyond the clip for a Box space)."""
    if isinstance(env.action_space, gym.spaces.Discrete):
        return torch.as_tensor(rng.integers(env.action_space.n, size=n))
    return torch.as_tensor(rng.uniform(-3, 3, size=(n, 1)))


def pair(env_id: str, **kw: Any) -> tuple[GymBatchedEnv, BatchedEnv]:
    """The adapter and the batched class of ``env_id``, seeded alike."""
    slow = GymBatchedEnv(env_id, generator=torch.Generator().manual_seed(0), **kw)
    fast = CLASSIC[env_id](generator=torch.Generator().manual_seed(0), **kw)
    return slow, fast


# ---------------------------------------------------------------- agreement with classic.py
@pytest.mark.parametrize("env_id", IDS)
def test_adapter_agrees_with_batched_class(env_id: str) -> None:
    rng = np.random.default_rng(0)
    slow, fast = pair(env_id)
    assert isinstance(slow, BatchedEnv)
    assert slow.observation_space == fast.observation_space
    assert slow.action_space == fast.action_space
    assert slow.max_episode_steps == fast.max_episode_steps
    assert slow.can_terminate == fast.can_terminate
    s = rows(env_id, 400, rng)
    a = actions_for(fast, 400, rng)
    got, want = slow.step(s, a), fast.step(s, a)
    torch.testing.assert_close(got.final_states, want.final_states, **TOL)
    torch.testing.assert_close(got.rewards, want.rewards, **TOL)
    assert torch.equal(got.terminated, want.terminated)
    assert torch.equal(got.truncated, want.truncated)
    assert got.truncated.any() and (got.terminated.any() or not fast.can_terminate)
    live = ~(want.terminated | want.truncated)
    torch.testing.assert_close(got.next_states[live], want.next_states[live], **TOL)
    assert (got.next_states[~live, -1] == 0).all()


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_adapter_follows_batched_rollouts(env_id: str) -> None:
    """Step by step along the batched env's own trajectories (resets included)."""
    rng = np.random.default_rng(1)
    slow, fast = pair(env_id)
    s = fast.reset(16)
    for _ in range(40):
        a = actions_for(fast, 16, rng)
        got, want = slow.step(s, a), fast.step(s, a)
        torch.testing.assert_close(got.final_states, want.final_states, **TOL)
        torch.testing.assert_close(got.rewards, want.rewards, **TOL)
        assert torch.equal(got.terminated, want.terminated)
        s = want.next_states


def test_step_after_a_termination_is_a_fresh_step() -> None:
    """CartPole's env counts steps after its end (reward 0, a warning): the adapter resets
    its stepping env after a termination, so the next row is a normal step."""
    slow = GymBatchedEnv("CartPole-v1")
    s = torch.tensor([[2.4, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]],
                     dtype=torch.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2):
            tr = slow.step(s, torch.tensor([1, 1]))
            assert tr.terminated.tolist() == [True, False]
            assert tr.rewards.tolist() == [1.0, 1.0]


def test_parameters_through_gymnasium_make() -> None:
    rng = np.random.default_rng(2)
    slow = GymBatchedEnv("Pendulum-v1", g=9.81, max_episode_steps=7)
    fast = CLASSIC["Pendulum-v1"](g=9.81, max_episode_steps=7)
    assert slow.max_episode_steps == 7
    s = fast.reset(50)
    s[:, -1] = torch.as_tensor(rng.integers(0, 7, size=50), dtype=torch.float64)
    a = actions_for(fast, 50, rng)
    got, want = slow.step(s, a), fast.step(s, a)
    torch.testing.assert_close(got.final_states, want.final_states, **TOL)
    assert torch.equal(got.truncated, want.truncated) and got.truncated.any()


@pytest.mark.parametrize("env_id", IDS)
def test_observe_agrees(env_id: str) -> None:
    rng = np.random.default_rng(3)
    slow, fast = pair(env_id)
    s = rows(env_id, 100, rng)
    got, want = slow.observe(s), fast.observe(s)
    assert got.shape == want.shape == (100, fast.obs_dim) and got.dtype == torch.float64
    if env_id in ("CartPole-v1", "MountainCar-v0"):  # the observation is the state
        assert torch.equal(got, want)
    else:  # the env's own _get_obs casts to float32
        torch.testing.assert_close(got, want.float().double(), rtol=0, atol=1e-7)


@pytest.mark.parametrize("env_id", IDS)
def test_reset(env_id: str) -> None:
    slow, fast = pair(env_id)
    s = slow.reset(300)
    assert s.shape == (300, fast.STATE_DIM + 1) and s.dtype == torch.float64
    assert (s[:, -1] == 0).all()
    ref = gym.make(env_id).unwrapped  # each row is the env's own reset with some seed
    ref.reset(seed=0)
    low = {"CartPole-v1": -0.05, "Acrobot-v1": -0.1, "MountainCar-v0": -0.6,
           "Pendulum-v1": -math.pi}[env_id]
    assert s[:, 0].min() >= low - 1e-8 and s[:, 0].max() <= -low + 1e-8
    again = GymBatchedEnv(env_id, generator=torch.Generator().manual_seed(0)).reset(300)
    assert torch.equal(s, again)
    other = GymBatchedEnv(env_id, generator=torch.Generator().manual_seed(1)).reset(300)
    assert not torch.equal(s, other)


def test_only_ended_rows_draw_seeds() -> None:
    rng = np.random.default_rng(4)
    slow = GymBatchedEnv("CartPole-v1", generator=torch.Generator().manual_seed(7))
    s = rows("CartPole-v1", 60, rng)
    a = actions_for(slow, 60, rng)
    g0 = slow.generator.get_state()
    tr = slow.step(s, a)
    done = tr.terminated | tr.truncated
    after = slow.generator.get_state()
    slow.generator.set_state(g0)
    assert torch.equal(tr.next_states[done], slow.reset(int(done.sum())))
    assert torch.equal(slow.generator.get_state(), after)


# ---------------------------------------------------------------- ids, custom envs, refusals
def test_module_colon_id() -> None:
    rng = np.random.default_rng(5)
    plain = GymBatchedEnv("CartPole-v1")
    prefixed = GymBatchedEnv("gymnasium.envs.classic_control:CartPole-v1")
    assert prefixed.env_id == "CartPole-v1" and prefixed.name.startswith("gymnasium.")
    s = rows("CartPole-v1", 30, rng)
    a = actions_for(plain, 30, rng)
    assert torch.equal(plain.step(s, a).final_states, prefixed.step(s, a).final_states)
    with pytest.raises(ValueError, match="no_such_module_xyz"):
        GymBatchedEnv("no_such_module_xyz:CartPole-v1")
    with pytest.raises(ValueError, match="unknown gymnasium env id 'NoSuchEnv-v0'"):
        GymBatchedEnv("NoSuchEnv-v0")


def test_custom_env_without_time_limit() -> None:
    env = GymBatchedEnv("RobustAcTest/Drift-v0", generator=torch.Generator().manual_seed(0))
    assert env.max_episode_steps is None and env.can_terminate and env.obs_dim == 1
    s = torch.tensor([[2.5, 1e6], [0.0, 3.0]], dtype=torch.float64)
    tr = env.step(s, torch.tensor([2, 0]))
    assert tr.final_states.tolist() == [[3.5, 1e6 + 1], [-1.0, 4.0]]
    assert tr.terminated.tolist() == [True, False] and not tr.truncated.any()
    assert tr.rewards.tolist() == [-3.5, -1.0]
    assert torch.equal(env.observe(s), s[:, :1])


@pytest.mark.parametrize(("env_id", "match"), [
    ("Taxi-v4", r"env 'Taxi-v4' cannot be restored to a given state: its unwrapped env has "
                r"no settable `state` attribute \(classic-control style\)"),
    ("RobustAcTest/ReadOnlyState-v0", "no settable `state` attribute.*AttributeError"),
    ("RobustAcTest/IgnoredState-v0", "does not change the env"),
])
def test_not_restorable(env_id: str, match: str) -> None:
    with pytest.raises(RestoreError, match=match) as err:
        GymBatchedEnv(env_id)
    assert isinstance(err.value, ValueError) and "\n" not in str(err.value)


def test_can_terminate_override() -> None:
    assert not GymBatchedEnv("Pendulum-v1").can_terminate
    assert GymBatchedEnv("MountainCarContinuous-v0").can_terminate
    assert not GymBatchedEnv("CartPole-v1", can_terminate=False).can_terminate
