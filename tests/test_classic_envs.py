"""The batched classic-control envs against gymnasium's own envs, transition by transition.

Every comparison puts gymnasium's unwrapped env in the same state, steps it with the same
action and compares successor, reward and termination; the state sets include rows near
the termination bounds (where a wrong comparison or a wrong order of updates shows).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
import torch
from classic_reference import (
    IDS,
    SIZES,
    STATES,
    TOL,
    gym_env,
    gym_reference,
    make,
    random_actions,
    with_clock,
)
from torch import Tensor

from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.protocol import BatchedEnv, Transition


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield



# ---------------------------------------------------------------- dynamics against gymnasium
@pytest.mark.parametrize("env_id", IDS)
def test_step_matches_gymnasium(env_id: str) -> None:
    rng = np.random.default_rng(1)
    env = make(env_id)
    states = with_clock(STATES[env_id](rng, SIZES[env_id]), clock=3.0)
    actions = random_actions(env, rng, states.shape[0])
    tr = env.step(states, actions)
    nxt, rewards, terminated = gym_reference(env_id, states, actions)
    np.testing.assert_allclose(tr.final_states[:, :-1].numpy(), nxt, **TOL)
    np.testing.assert_allclose(tr.rewards.numpy(), rewards, **TOL)
    np.testing.assert_array_equal(tr.terminated.numpy(), terminated)
    assert not tr.truncated.any()
    assert (tr.final_states[:, -1] == 4.0).all()
    assert tr.rewards.dtype == torch.float64 and tr.terminated.dtype == torch.bool
    if env.can_terminate:  # the near-bound sets must exercise both outcomes
        assert 0.05 < terminated.mean() < 0.95
    else:
        assert not terminated.any()


def test_cartpole_bounds_are_strict() -> None:
    """x = ±2.4 and θ = ±12° exactly are still alive (gymnasium uses strict >)."""
    env = make("CartPole-v1")
    thr = 12 * 2 * math.pi / 360
    on = torch.tensor([[2.4, 0.0, 0.0, 0.0], [-2.4, 0.0, 0.0, 0.0],
                       [0.0, 0.0, thr, 0.0], [0.0, 0.0, -thr, 0.0]], dtype=torch.float64)
    tr = env.step(with_clock(on), torch.tensor([1, 0, 1, 0]))
    assert not tr.terminated.any()
    assert tr.final_states[0, 0] == 2.4 and tr.final_states[2, 2] == thr
    eps = torch.tensor([[2.4 + 1e-12, 0.0, 0.0, 0.0]], dtype=torch.float64)
    assert env.step(with_clock(eps), torch.tensor([1])).terminated.all()


def test_mountaincar_left_wall_stops_the_car() -> None:
    env = make("MountainCar-v0")
    tr = env.step(with_clock(torch.tensor([[-1.19, -0.05]], dtype=torch.float64)),
                  torch.tensor([0]))
    assert tr.final_states[0, 0] == -1.2 and tr.final_states[0, 1] == 0.0


@pytest.mark.parametrize("env_id", IDS)
def test_rollout_matches_gymnasium(env_id: str) -> None:
    """Along an episode of gymnasium's own env from its own reset (so with its float32 casts),
    every transition is reproduced (each step starts from gymnasium's state: the chaotic
    envs would otherwise amplify the last-bit differences of sin/cos)."""
    env = make(env_id)
    ref = gym.make(env_id).unwrapped
    ref.reset(seed=3)
    rng = np.random.default_rng(3)
    for t in range(150):
        s = with_clock(torch.as_tensor(np.asarray(ref.state, dtype=np.float64))[None], t)
        a = random_actions(env, rng, 1)
        _, reward, terminated, _, _ = ref.step(a[0].numpy() if a.dim() > 1 else int(a[0]))
        tr = env.step(s, a)
        np.testing.assert_allclose(tr.final_states[0, :-1].numpy(),
                                   np.asarray(ref.state, dtype=np.float64), **TOL)
        assert float(tr.rewards[0]) == pytest.approx(reward, rel=1e-11, abs=1e-12)
        assert bool(tr.terminated[0]) == terminated
        if terminated:
            break


# ---------------------------------------------------------------- observations
def gym_obs(env: gym.Env) -> np.ndarray:
    """Gymnasium's observation of its current state."""
    for name in ("_get_obs", "_get_ob"):
        if hasattr(env, name):
            return getattr(env, name)()
    return np.array(env.state, dtype=np.float32)


@pytest.mark.parametrize("env_id", IDS)
def test_observe_matches_gymnasium(env_id: str) -> None:
    rng = np.random.default_rng(2)
    env = make(env_id)
    states = with_clock(STATES[env_id](rng, 200), clock=7.0)
    obs = env.observe(states)
    assert obs.shape == (states.shape[0], env.obs_dim) and obs.dtype == torch.float64
    assert env.obs_dim == env.observation_space.shape[0]
    ref = gym_env(env_id)
    expected = []
    for row in states[:, :-1].numpy():
        ref.state = row.copy()
        expected.append(gym_obs(ref))
    np.testing.assert_allclose(obs.numpy(), np.stack(expected).astype(np.float64),
                               rtol=1e-6, atol=1e-7)  # gymnasium casts observations to float32


# ---------------------------------------------------------------- spaces and attributes
@pytest.mark.parametrize("env_id", IDS)
def test_protocol_and_spaces(env_id: str) -> None:
    env = make(env_id)
    ref = gym.make(env_id)
    assert isinstance(env, BatchedEnv)
    assert env.name == env_id and env.gamma == 0.99 and env.device == torch.device("cpu")
    assert env.observation_space == ref.observation_space
    assert env.action_space == ref.action_space
    assert env.max_episode_steps == ref.spec.max_episode_steps
    assert env.can_terminate == (env_id != "Pendulum-v1")
    assert set(CLASSIC) == set(IDS)


# ---------------------------------------------------------------- clock, truncation, reset
@pytest.mark.parametrize("env_id", IDS)
def test_truncation_at_max_episode_steps(env_id: str) -> None:
    env = make(env_id)
    T = env.max_episode_steps
    s0 = env.reset(3)
    s0[:, -1] = torch.tensor([T - 2, T - 1, T - 1], dtype=torch.float64)
    if env.can_terminate:  # the third row terminates on its last step
        s0[2, :-1] = {"CartPole-v1": torch.tensor([2.4, 1.0, 0.0, 0.0]),
                      "Acrobot-v1": torch.tensor([math.pi, 0.0, 0.0, 0.0]),
                      "MountainCar-v0": torch.tensor([0.55, 0.05])}[env_id]
    a = random_actions(env, np.random.default_rng(0), 3)
    tr = env.step(s0, a)
    assert tr.final_states[:, -1].tolist() == [T - 1, T, T]
    assert tr.truncated.tolist() == [False, True, not env.can_terminate]
    assert tr.terminated.tolist() == [False, False, env.can_terminate]
    assert tr.next_states[1:, -1].tolist() == [0.0, 0.0]  # both restarted
    assert torch.equal(tr.next_states[0], tr.final_states[0])
    # a terminal row's truncated is False, so done = terminated | truncated counts it once
    assert not (tr.terminated & tr.truncated).any()


def test_no_time_limit() -> None:
    env = make("Pendulum-v1", max_episode_steps=None)
    s = env.reset(4)
    s[:, -1] = 1e6
    tr = env.step(s, torch.zeros(4, 1, dtype=torch.float64))
    assert not tr.truncated.any() and torch.equal(tr.next_states, tr.final_states)
    with pytest.raises(ValueError, match="max_episode_steps"):
        make("Pendulum-v1", max_episode_steps=0)


RESET_BOUNDS = {"CartPole-v1": [(-0.05, 0.05)] * 4, "Acrobot-v1": [(-0.1, 0.1)] * 4,
                "MountainCar-v0": [(-0.6, -0.4), (0.0, 0.0)],
                "Pendulum-v1": [(-math.pi, math.pi), (-1.0, 1.0)]}


@pytest.mark.parametrize("env_id", IDS)
def test_reset_distribution(env_id: str) -> None:
    env = make(env_id)
    s = env.reset(20_000)
    assert s.shape == (20_000, env.STATE_DIM + 1) and s.dtype == torch.float64
    assert (s[:, -1] == 0).all()
    for j, (lo, hi) in enumerate(RESET_BOUNDS[env_id]):
        col = s[:, j]
        assert lo - 1e-8 <= col.min() and col.max() <= hi + 1e-8  # float32 casts
        if hi > lo:  # uniform: mean, spread and both ends reached
            width = hi - lo
            assert abs(float(col.mean()) - (lo + hi) / 2) < 0.02 * width
            assert abs(float(col.std()) - width / math.sqrt(12)) < 0.02 * width
            assert col.min() < lo + 0.01 * width and col.max() > hi - 0.01 * width
    if env_id == "Acrobot-v1":  # gymnasium casts it to float32
        assert torch.equal(s[:, :-1], s[:, :-1].float().double())


def test_reset_uses_the_generator_only() -> None:
    a, b = make("CartPole-v1", seed=5), make("CartPole-v1", seed=5)
    torch.manual_seed(0)
    x = a.reset(10)
    torch.manual_seed(1)
    assert torch.equal(x, b.reset(10))
    assert not torch.equal(x, make("CartPole-v1", seed=6).reset(10))


@pytest.mark.parametrize("env_id", IDS)
def test_only_done_rows_are_redrawn(env_id: str) -> None:
    env = make(env_id, seed=4)
    rng = np.random.default_rng(4)
    states = with_clock(STATES[env_id](rng, 300))
    states[::7, -1] = env.max_episode_steps - 1  # some truncate
    actions = random_actions(env, rng, states.shape[0])
    g0 = env.generator.get_state()
    tr = env.step(states, actions)
    done = tr.terminated | tr.truncated
    assert done.any() and not done.all()
    assert torch.equal(tr.next_states[~done], tr.final_states[~done])
    after_step = env.generator.get_state()
    env.generator.set_state(g0)
    fresh = env.reset(int(done.sum()))
    assert torch.equal(tr.next_states[done], fresh)
    assert torch.equal(env.generator.get_state(), after_step)  # nothing else was drawn


@pytest.mark.parametrize("env_id", IDS)
def test_deterministic_rollouts(env_id: str) -> None:
    def run() -> Tensor:
        env = make(env_id, seed=9)
        rng = np.random.default_rng(9)
        s = env.reset(64)
        for _ in range(30):
            s = env.step(s, random_actions(env, rng, 64)).next_states
        return s
    assert torch.equal(run(), run())


@pytest.mark.parametrize(("env_id", "actions"), [
    ("CartPole-v1", torch.tensor([0, 2])), ("Acrobot-v1", torch.tensor([-1, 0])),
    ("MountainCar-v0", torch.tensor([0.0, 1.0])), ("CartPole-v1", torch.tensor([1])),
    ("Pendulum-v1", torch.zeros(1, 1, dtype=torch.float64))])
def test_bad_actions_raise(env_id: str, actions: Tensor) -> None:
    env = make(env_id)
    with pytest.raises(ValueError, match="actions"):
        env.step(env.reset(2), actions)


def test_transition_type() -> None:
    env = make("MountainCar-v0")
    tr = env.step(env.reset(2), torch.tensor([0, 2]))
    assert isinstance(tr, Transition) and tr.next_states.shape == (2, 3)
