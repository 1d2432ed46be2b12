"""The batched classic-control envs' physical parameters against gymnasium's envs with the
same attributes set: each parameter moves the step, rows that carry their physics keep it
through any batch, and disallowed values raise."""

from __future__ import annotations

import math
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
import torch
from classic_reference import (
    IDS,
    STATES,
    TOL,
    acrobot_states,
    cartpole_states,
    gym_env,
    gym_reference,
    gym_step,
    make,
    random_actions,
    with_clock,
)
from torch import Tensor

from robust_ac.envs.classic import (
    CLASSIC,
    BatchedAcrobot,
    BatchedCartPole,
    BatchedMountainCar,
    BatchedPendulum,
)
from robust_ac.envs.protocol import BatchedEnv, Perturbable, Transition


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield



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
