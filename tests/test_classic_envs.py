"""The batched classic-control envs against gymnasium's own envs, transition by transition.

Every comparison puts gymnasium's unwrapped env in the same state, steps it with the same
action and compares successor, reward and termination; the state sets include rows near
the termination bounds (where a wrong comparison or a wrong order of updates shows).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import Tensor

from robust_ac.envs.classic import (
    CLASSIC,
    BatchedAcrobot,
    BatchedCartPole,
    BatchedMountainCar,
    BatchedPendulum,
)
from robust_ac.envs.protocol import BatchedEnv, Perturbable, Transition

IDS = ["CartPole-v1", "Acrobot-v1", "MountainCar-v0", "Pendulum-v1"]
TOL = {"rtol": 1e-11, "atol": 1e-12}  # numpy's and torch's sin/cos differ in the last bits


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield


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


# ---------------------------------------------------------------- physical parameters
FIXED: dict[str, tuple[list[float], Tensor]] = {
    "CartPole-v1": ([0.1, 0.3, 0.05, -0.2], torch.tensor([1])),
    "Acrobot-v1": ([0.4, -0.7, 1.0, -2.0], torch.tensor([2])),
    "MountainCar-v0": ([-0.3, 0.02], torch.tensor([2])),
    "Pendulum-v1": ([1.0, 0.5], torch.tensor([[1.5]], dtype=torch.float64)),
}


@pytest.mark.parametrize("env_id", IDS)
def test_each_parameter_changes_the_step(env_id: str) -> None:
    phys, action = FIXED[env_id]
    s = with_clock(torch.tensor([phys], dtype=torch.float64))
    nominal = make(env_id)
    base = nominal.step(s, action).final_states
    ref, _, _ = gym_reference(env_id, s, action)
    np.testing.assert_allclose(base[0, :-1].numpy(), ref[0], **TOL)
    explicit = make(env_id, **nominal.DEFAULTS).step(s, action).final_states
    assert torch.equal(explicit, base)
    for name in type(nominal).PARAMS:
        moved = make(env_id, **{name: nominal.DEFAULTS[name] * 1.5}).step(s, action)
        assert (moved.final_states - base).abs().max() > 1e-6, name


def test_cartpole_parameters_match_gymnasium_with_derived_quantities() -> None:
    """Perturbed CartPole equals gymnasium's with the same attributes *and* the derived
    ``total_mass``/``polemass_length`` recomputed (gymnasium computes them once)."""
    params = {"length": 0.8, "masspole": 0.25, "masscart": 1.4, "force_mag": 7.0,
              "gravity": 11.0}
    rng = np.random.default_rng(5)
    s = with_clock(cartpole_states(rng, 300))
    a = torch.as_tensor(rng.integers(2, size=s.shape[0]))
    tr = make("CartPole-v1", **params).step(s, a)
    ref = gym_env("CartPole-v1")
    for k, v in params.items():
        setattr(ref, k, v)
    ref.total_mass = ref.masspole + ref.masscart
    ref.polemass_length = ref.masspole * ref.length
    for i in range(s.shape[0]):
        nxt, _, term = gym_step(ref, s[i, :-1].numpy(), a[i])
        np.testing.assert_allclose(tr.final_states[i, :-1].numpy(), nxt, **TOL)
        assert bool(tr.terminated[i]) == term


def test_pendulum_and_mountaincar_parameters_match_gymnasium() -> None:
    rng = np.random.default_rng(6)
    for env_id, params in [("Pendulum-v1", {"m": 1.3, "l": 0.7, "g": 9.81}),
                           ("MountainCar-v0", {"force": 0.0015, "gravity": 0.002})]:
        s = with_clock(STATES[env_id](rng, 200))
        env = make(env_id, **params)
        a = random_actions(env, rng, s.shape[0])
        tr = env.step(s, a)
        ref = gym_env(env_id)
        for k, v in params.items():
            setattr(ref, k, v)
        for i in range(s.shape[0]):
            nxt, reward, _ = gym_step(ref, s[i, :-1].numpy(), a[i])
            np.testing.assert_allclose(tr.final_states[i, :-1].numpy(), nxt, **TOL)
            assert float(tr.rewards[i]) == pytest.approx(reward, rel=1e-11, abs=1e-12)


def test_acrobot_parameters_scale_com_and_inertia() -> None:
    """With link masses/lengths chosen so both moments of inertia agree (m1 l1² = m2 l2² = 2),
    the dynamics are gymnasium's with LINK_COM_POS_i = l_i / 2 and LINK_MOI = 2."""
    params = {"link_length_1": 1.0, "link_length_2": 2.0, "link_mass_1": 2.0,
              "link_mass_2": 0.5}
    rng = np.random.default_rng(7)
    s = with_clock(acrobot_states(rng, 150))
    a = torch.as_tensor(rng.integers(3, size=s.shape[0]))
    tr = make("Acrobot-v1", **params).step(s, a)
    ref = gym_env("Acrobot-v1")
    ref.LINK_LENGTH_1, ref.LINK_LENGTH_2 = 1.0, 2.0
    ref.LINK_MASS_1, ref.LINK_MASS_2 = 2.0, 0.5
    ref.LINK_COM_POS_1, ref.LINK_COM_POS_2, ref.LINK_MOI = 0.5, 1.0, 2.0
    for i in range(s.shape[0]):
        nxt, _, _ = gym_step(ref, s[i, :-1].numpy(), a[i])
        np.testing.assert_allclose(tr.final_states[i, :-1].numpy(), nxt, rtol=1e-10,
                                   atol=1e-10)
    # termination: the tip (l1 = 1, l2 = 2) above the line at height 1
    f = tr.final_states
    height = -torch.cos(f[:, 0]) - 2.0 * torch.cos(f[:, 0] + f[:, 1])
    assert torch.equal(tr.terminated, height > 1.0)


# three parameter sets per env (the nominal one first) that gymnasium's env reproduces once
# its attributes are set (Acrobot: lengths and masses with m_i l_i² equal, gymnasium's
# LINK_MOI, and the centres of mass at l_i / 2)
PARAM_SETS: dict[str, list[dict[str, float]]] = {
    "CartPole-v1": [{}, {"length": 0.8, "masspole": 0.25, "masscart": 1.4, "force_mag": 7.0,
                         "gravity": 11.0}, {"length": 0.3, "gravity": 4.0}],
    "Acrobot-v1": [{}, {"link_mass_1": 1.5, "link_mass_2": 1.5},
                   {"link_length_1": 1.0, "link_length_2": 2.0, "link_mass_1": 2.0,
                    "link_mass_2": 0.5}],
    "MountainCar-v0": [{}, {"force": 0.0015, "gravity": 0.002}, {"gravity": 0.004}],
    "Pendulum-v1": [{}, {"m": 1.3, "l": 0.7, "g": 9.81}, {"g": 3.0}],
}


def gym_with(env_id: str, params: dict[str, float]) -> gym.Env:
    """Gymnasium's unwrapped env with the batched env's ``params`` (and what follows from
    them) set on it."""
    ref = gym_env(env_id)
    full = {**CLASSIC[env_id].DEFAULTS, **params}
    if env_id == "CartPole-v1":
        for k, v in full.items():
            setattr(ref, k, v)
        ref.total_mass = ref.masspole + ref.masscart
        ref.polemass_length = ref.masspole * ref.length
    elif env_id == "Acrobot-v1":
        ref.LINK_LENGTH_1, ref.LINK_LENGTH_2 = full["link_length_1"], full["link_length_2"]
        ref.LINK_MASS_1, ref.LINK_MASS_2 = full["link_mass_1"], full["link_mass_2"]
        ref.LINK_COM_POS_1 = full["link_length_1"] / 2
        ref.LINK_COM_POS_2 = full["link_length_2"] / 2
        moi = full["link_mass_1"] * full["link_length_1"] ** 2
        assert moi == full["link_mass_2"] * full["link_length_2"] ** 2
        ref.LINK_MOI = moi
    else:
        for k, v in full.items():
            setattr(ref, k, v)
    return ref


def carrying_batch(env_id: str, rng: np.random.Generator, n: int
                   ) -> tuple[BatchedEnv, Tensor, Tensor, Tensor]:
    """An env, ``n`` rows carrying ``PARAM_SETS`` (row i: set i % 3; clocks near the time
    limit so that some truncate), each row's set index and actions."""
    env = make(env_id)
    phys = STATES[env_id](rng, n)[torch.as_tensor(rng.permutation(n))][:n]
    limit = env.max_episode_steps
    clock = torch.as_tensor(rng.integers(limit - 3, limit, size=n), dtype=torch.float64)
    rows = torch.cat([phys, clock[:, None]], 1)
    which = torch.arange(n) % 3
    per_copy = {}
    for name in env.PARAMS:
        values = torch.tensor([ps.get(name, env.DEFAULTS[name]) for ps in PARAM_SETS[env_id]],
                              dtype=torch.float64)
        per_copy[name] = values[which]
    return env, env.with_physics(rows, **per_copy), which, random_actions(env, rng, n)


def assert_same(got: Transition, want: Transition) -> None:
    for g, w in zip(got, want, strict=True):
        if g is not w:
            assert torch.equal(g, w)


@pytest.mark.parametrize("env_id", IDS)
def test_physics_travels_with_the_state(env_id: str) -> None:
    """Rows carrying three parameter sets: a shrunk, re-ordered or concatenated batch steps
    each row as the full batch did and as the row alone does, bit for bit (successor,
    reward, flags, and the fresh start of an ended copy keeps its physics); each row is
    gymnasium's step with that row's parameters set on ``unwrapped``."""
    rng = np.random.default_rng(8)
    env, s, which, a = carrying_batch(env_id, rng, 90)
    assert s.shape == (90, env.STATE_DIM + len(env.PARAMS) + 1)
    full = env.step(s, a)
    d, width = env.STATE_DIM, s.shape[1]
    carried = s[:, d:-1]
    for out in (full.final_states, full.next_states):  # every row keeps its parameters
        assert out.shape == (90, width) and torch.equal(out[:, d:-1], carried)
    done = full.terminated | full.truncated
    assert done.any() and full.truncated.any()
    assert (full.next_states[done, -1] == 0).all()
    # shrunk and re-ordered, then concatenated with a repeat of some rows
    perm = torch.as_tensor(rng.permutation(90)[:57])
    sub = env.step(s[perm], a[perm])
    for got, want in zip(sub[1:], full[1:], strict=True):
        assert torch.equal(got, want[perm])
    cat = torch.cat([perm, perm[:7], torch.arange(5)])
    again = env.step(s[cat], a[cat])
    assert torch.equal(again.final_states, full.final_states[cat])
    assert torch.equal(again.rewards, full.rewards[cat])
    live = ~done
    assert torch.equal(sub.next_states[live[perm]], full.next_states[perm][live[perm]])
    for i in (0, 1, 2, 40, 89):  # alone
        one = env.step(s[i:i + 1], a[i:i + 1])
        assert torch.equal(one.final_states[0], full.final_states[i])
        assert torch.equal(one.rewards[0], full.rewards[i])
    # against gymnasium, each row with its own parameters
    for k, params in enumerate(PARAM_SETS[env_id]):
        ref = gym_with(env_id, params)
        rows = (which == k).nonzero()[:, 0]
        for i in rows.tolist():
            nxt, reward, term = gym_step(ref, s[i, :d].numpy(), a[i])
            np.testing.assert_allclose(full.final_states[i, :d].numpy(), nxt, **TOL)
            if env_id != "Acrobot-v1" or k < 2:  # gymnasium's goal line ignores the lengths
                assert float(full.rewards[i]) == pytest.approx(reward, rel=1e-11, abs=1e-12)
                assert bool(full.terminated[i]) == term


@pytest.mark.parametrize("env_id", IDS)
def test_plain_and_carrying_rows_agree_at_the_env_values(env_id: str) -> None:
    """A row carrying the env's own values is stepped exactly as the plain row; the fresh
    starts of ended rows draw the same random numbers."""
    rng = np.random.default_rng(9)
    env = make(env_id, seed=3)
    plain = with_clock(STATES[env_id](rng, 40), clock=float(env.max_episode_steps - 1))
    plain[::2, -1] = 0.0
    a = random_actions(env, rng, plain.shape[0])
    want = env.step(plain, a)
    env.generator.manual_seed(3)
    got = env.step(env.with_physics(plain), a)
    d = env.STATE_DIM
    for g, w in [(got.final_states, want.final_states), (got.next_states, want.next_states)]:
        assert torch.equal(g[:, :d], w[:, :d]) and torch.equal(g[:, -1], w[:, -1])
    assert torch.equal(got.rewards, want.rewards)
    assert torch.equal(got.terminated, want.terminated)
    assert torch.equal(got.truncated, want.truncated)
    assert torch.equal(env.observe(got.final_states), env.observe(want.final_states))
    assert torch.equal(env.physics(plain)[env.PARAMS[0]],
                       torch.full((plain.shape[0],), env.DEFAULTS[env.PARAMS[0]],
                                  dtype=torch.float64))


def test_reset_rows_carry_the_current_parameters() -> None:
    """``carry_physics=True``: reset rows hold the env's values when made; set_params later
    moves new rows only; a stored row put back keeps its own physics (plain rows do not)."""
    env = BatchedCartPole(generator=torch.Generator().manual_seed(0), carry_physics=True)
    early = env.reset(4)
    assert early.shape == (4, 10) and (early[:, 4] == 0.5).all() and (early[:, -1] == 0).all()
    env.set_params(length=1.0)
    late = env.reset(4)
    assert (late[:, 4] == 1.0).all() and (early[:, 4] == 0.5).all()
    both = torch.cat([late, early])
    tr = env.step(both, torch.ones(8, dtype=torch.long))
    alone = BatchedCartPole().step(early[:, [0, 1, 2, 3, 9]], torch.ones(4, dtype=torch.long))
    assert torch.equal(tr.final_states[4:, :4], alone.final_states[:, :4])
    assert not torch.equal(tr.final_states[:4, :4],
                           BatchedCartPole().step(late[:, [0, 1, 2, 3, 9]],
                                                  torch.ones(4, dtype=torch.long))
                           .final_states[:, :4])
    assert env.physics(both)["length"].tolist() == [1.0] * 4 + [0.5] * 4
    moved = env.perturbed(gravity=3.0)
    assert moved.params["length"] == 1.0 and moved.params["gravity"] == 3.0
    assert moved.carry_physics and env.params["gravity"] == 9.8


def test_carrying_rows_are_checked() -> None:
    assert all(isinstance(cls(), Perturbable) for cls in CLASSIC.values())
    env = BatchedCartPole()
    s = env.reset(3)
    with pytest.raises(ValueError, match=r"'length' = -1.0 \(copy 1\)"):
        env.with_physics(s, length=torch.tensor([0.5, -1.0, 0.5]))
    with pytest.raises(ValueError, match="2 values for 3 states"):
        env.with_physics(s, length=torch.ones(2))
    with pytest.raises(ValueError, match="shape"):
        env.with_physics(s, length=torch.ones(3, 2))
    with pytest.raises(ValueError, match="unknown parameter 'lenght'"):
        env.with_physics(s, lenght=0.5)
    with pytest.raises(ValueError, match="per-copy values travel with the states"):
        env.set_params(length=torch.ones(3))
    with pytest.raises(ValueError, match=r"allowed: \(B, 5\).*\(B, 10\)"):
        env.step(s[:, :4], torch.ones(3, dtype=torch.long))
    wide = env.with_physics(s, masspole=0.2)
    assert torch.equal(env.with_physics(wide)[:, :], wide)  # already carrying: unchanged
    assert env.physics(wide)["masspole"].tolist() == [0.2] * 3


def test_set_params_recomputes_derived_quantities() -> None:
    env = BatchedCartPole()
    env.set_params(masspole=0.3, length=0.7)
    assert env.total_mass == pytest.approx(1.3) and env.polemass_length == pytest.approx(0.21)
    assert env.params["masspole"] == 0.3 and env.params["masscart"] == 1.0


BAD = [
    (BatchedCartPole, {"lenght": 0.5}, "unknown parameter 'lenght'"),
    (BatchedCartPole, {"masspole": 0.0}, "'masspole'"),
    (BatchedCartPole, {"length": -0.5}, "'length'"),
    (BatchedCartPole, {"gravity": -9.8}, "'gravity'"),
    (BatchedCartPole, {"force_mag": math.inf}, "'force_mag'"),
    (BatchedCartPole, {"masscart": math.nan}, "'masscart'"),
    (BatchedCartPole, {"length": "long"}, "'length'"),
    (BatchedCartPole, {"length": torch.ones(2)}, "tensor"),
    (BatchedAcrobot, {"link_mass_2": -1.0}, "'link_mass_2'"),
    (BatchedAcrobot, {"LINK_MOI": 2.0}, "unknown"),
    (BatchedMountainCar, {"force": -0.001}, "'force'"),
    (BatchedPendulum, {"l": 0.0}, "'l'"),
    (BatchedPendulum, {"max_speed": 9.0}, "unknown"),
]


@pytest.mark.parametrize(("cls", "kw", "match"), BAD)
def test_bad_parameters_raise(cls: type, kw: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match) as err:
        cls(**kw)
    assert "\n" not in str(err.value)
    env = cls()
    with pytest.raises(ValueError, match=match):
        env.set_params(**kw)
    assert env.params == cls.DEFAULTS  # a failed set_params changes nothing


def test_zero_gravity_and_force_are_allowed() -> None:
    env = BatchedMountainCar(gravity=0.0, force=0.0)
    tr = env.step(with_clock(torch.tensor([[-0.5, 0.01]], dtype=torch.float64)),
                  torch.tensor([2]))
    assert tr.final_states[0, 1] == 0.01
    # a car parked on the goal has velocity exactly 0: that counts (gymnasium's >=)
    parked = with_clock(torch.tensor([[0.55, 0.0]], dtype=torch.float64))
    tr = env.step(parked, torch.tensor([1]))
    ref = gym_env("MountainCar-v0")
    ref.gravity, ref.force = 0.0, 0.0
    _, _, terminated = gym_step(ref, parked[0, :-1].numpy(), torch.tensor(1))
    assert terminated and bool(tr.terminated[0])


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
