"""The batched MuJoCo envs (``robust_ac.envs.mujoco_batch``) against gymnasium's v5 envs.

From the same (qpos, qvel) rows and actions, every transition's observation, reward,
termination and truncation equals gymnasium's (states from random-action rollouts, which
fall over, and states placed at the healthy bounds); the reset distribution is gymnasium's
(Kolmogorov-Smirnov against gymnasium's own resets and against the exact law); per-copy
physics equals gymnasium's env with its model edited the same way (as M2TD3 and RRLS edit
it); rows carry their physics; domain randomisation draws from its box.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import gymnasium.envs.mujoco
import numpy as np
import pytest
import torch

from robust_ac.envs.mujoco_batch import (
    MUJOCO,
    BatchedHopper,
    BatchedInvertedPendulum,
    MujocoBatchedEnv,
)
from robust_ac.envs.protocol import BatchedEnv, Perturbable

IDS = sorted(MUJOCO)
REWARD_TOL = 1e-12  # the control cost's sum of squares may be added in another order


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    yield


def make(env_id: str, seed: int = 0, **kw: object) -> MujocoBatchedEnv:
    return MUJOCO[env_id](generator=torch.Generator().manual_seed(seed), threads=1,
                          **kw)  # type: ignore[arg-type]


def oracle(env_id: str) -> gym.Env:
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    return env


def gym_step(g: gym.Env, row: np.ndarray, action: np.ndarray, nq: int, d: int
             ) -> tuple[np.ndarray, float, bool]:
    """gymnasium's step from ``row`` (warm start cleared, as our rows are loaded)."""
    g.data.qacc_warmstart[:] = 0.0  # type: ignore[attr-defined]
    g.set_state(row[:nq], row[nq:d])  # type: ignore[attr-defined]
    obs, reward, terminated, _, _ = g.step(action)
    return obs, float(reward), bool(terminated)


def bound_rows(env: MujocoBatchedEnv, n: int, rng: np.random.Generator) -> torch.Tensor:
    """Rows whose successors straddle the healthy bounds: the height and angle placed a
    hair's breadth on either side of each bound (the step moves them by ~1e-3); for
    HalfCheetah, which has none, rows turned to any angle."""
    rows = env.reset(n).numpy().copy()
    k = env.kwargs
    if env.name == "InvertedPendulum-v5":
        rows[:, 1] = rng.choice([-1, 1], n) * (0.2 + rng.uniform(-2e-3, 2e-3, n))
    elif "healthy_z_range" not in k:  # HalfCheetah has no bounds: turned over, any angle
        rows[:, 2] = rng.uniform(-math.pi, math.pi, n)
    else:
        z_lo, z_hi = k["healthy_z_range"]
        a_lo, a_hi = k["healthy_angle_range"]
        which = rng.integers(0, 3, n)
        rows[which == 0, 1] = z_lo + rng.uniform(-3e-3, 3e-3, (which == 0).sum())
        if math.isfinite(z_hi):
            rows[which == 1, 1] = z_hi + rng.uniform(-3e-3, 3e-3, (which == 1).sum())
        sign = rng.choice([-1, 1], (which == 2).sum())
        rows[which == 2, 2] = np.where(sign > 0, a_hi, a_lo) + rng.uniform(-3e-3, 3e-3,
                                                                            sign.shape)
    rows[:, env.nq:env.STATE_DIM] += rng.uniform(-0.5, 0.5, (n, env.nv))
    return torch.as_tensor(rows)


@pytest.mark.parametrize("env_id", IDS)
def test_transitions_match_gymnasium(env_id: str) -> None:
    """Rollouts under random actions (beyond the control range too: the control cost is of
    the unclipped action) and rows at the healthy bounds: gymnasium's obs bit for bit,
    reward to rounding, the same terminations, both outcomes at the bounds."""
    env, g = make(env_id), oracle(env_id)
    rng = np.random.default_rng(1)
    high = float(env.action_space.high[0])  # type: ignore[attr-defined]
    d = env.STATE_DIM
    states = env.reset(24)
    checked: list[bool] = []
    for t in range(40):
        if t == 20:
            states = bound_rows(env, 24, rng)
        actions = torch.as_tensor(rng.uniform(-1.3 * high, 1.3 * high, (24, env.nu)))
        tr = env.step(states, actions)
        obs = env.observe(tr.final_states).numpy()
        for i in range(0, 24, 3 if t < 20 else 1):
            o, r, term = gym_step(g, states[i].numpy(), actions[i].numpy(), env.nq, d)
            np.testing.assert_array_equal(obs[i], o)
            assert abs(float(tr.rewards[i]) - r) <= REWARD_TOL * max(1.0, abs(r))
            assert bool(tr.terminated[i]) == term
            if t >= 20:
                checked.append(term)
        states = tr.next_states
    if env.can_terminate:  # the bound rows end on both sides
        assert 0 < sum(checked) < len(checked)
    else:
        assert not any(checked)


@pytest.mark.parametrize("env_id", IDS)
def test_truncation_matches_gymnasium_time_limit(env_id: str) -> None:
    """At 999 elapsed steps the next step is truncated, as gymnasium's TimeLimit (set to
    the same elapsed count) says; the final state is the successor, the next a reset."""
    env = make(env_id)
    wrapped = gym.make(env_id)
    assert wrapped.spec is not None and env.max_episode_steps == wrapped.spec.max_episode_steps
    wrapped.reset(seed=0)
    u = wrapped.unwrapped
    row = env.reset(1)
    row[0, -1] = 999.0
    u.data.qacc_warmstart[:] = 0.0  # type: ignore[attr-defined]
    u.set_state(row[0, : env.nq].numpy(), row[0, env.nq: env.STATE_DIM].numpy())  # type: ignore[attr-defined]
    limit = wrapped
    while not isinstance(limit, gym.wrappers.TimeLimit):
        limit = limit.env  # type: ignore[assignment]
    limit._elapsed_steps = 999
    action = np.zeros(env.nu)
    obs, _, term, trunc, _ = wrapped.step(action)
    tr = env.step(row, torch.zeros(1, env.nu, dtype=torch.float64))
    assert bool(tr.truncated[0]) == (trunc and not term) and bool(tr.terminated[0]) == term
    np.testing.assert_array_equal(env.observe(tr.final_states)[0].numpy(), obs)
    if not term:
        assert float(tr.final_states[0, -1]) == 1000.0 and float(tr.next_states[0, -1]) == 0.0


def ks_statistic(a: np.ndarray, b: np.ndarray) -> float:
    """The two-sample Kolmogorov-Smirnov statistic sup |F_a - F_b|."""
    grid = np.sort(np.concatenate([a, b]))
    fa = np.searchsorted(np.sort(a), grid, side="right") / a.size
    fb = np.searchsorted(np.sort(b), grid, side="right") / b.size
    return float(np.abs(fa - fb).max())


def ks_critical(n: int, m: int, alpha: float = 1e-3) -> float:
    """The asymptotic two-sample KS critical value at level ``alpha``."""
    return math.sqrt(-math.log(alpha / 2) / 2) * math.sqrt((n + m) / (n * m))


def gym_resets(env_id: str, n: int) -> np.ndarray:
    g = gym.make(env_id).unwrapped
    out = []
    for seed in range(n):
        g.reset(seed=seed)
        out.append(np.concatenate([g.data.qpos, g.data.qvel]))  # type: ignore[attr-defined]
    return np.array(out)


@pytest.mark.parametrize("env_id", IDS)
def test_reset_distribution_matches_gymnasium(env_id: str) -> None:
    """Every coordinate of our resets against 400 of gymnasium's (KS at level 1e-3), and
    the mean and spread of the exact law; the test can fail: a noise scale of 2x is
    rejected."""
    env = make(env_id)
    ours = env.reset(4000)
    assert (ours[:, -1] == 0).all() and ours.shape[1] == env.STATE_DIM + 1
    ours_np = ours[:, :-1].numpy()
    theirs = gym_resets(env_id, 400)
    crit = ks_critical(4000, 400)
    wider = make(env_id, kwargs={"reset_noise_scale": 2 * env.kwargs["reset_noise_scale"]})
    wide_np = wider.reset(4000)[:, :-1].numpy()
    s = env.kwargs["reset_noise_scale"]
    for j in range(env.STATE_DIM):
        assert ks_statistic(ours_np[:, j], theirs[:, j]) < crit, j
        assert ks_statistic(wide_np[:, j], theirs[:, j]) > crit, j  # the negative control
        centre = env.model.qpos0[j] if j < env.nq else 0.0
        gaussian = env.name == "HalfCheetah-v5" and j >= env.nq
        spread = s if gaussian else s / math.sqrt(3)
        assert abs(ours_np[:, j].mean() - centre) < 5 * spread / math.sqrt(4000)
        assert abs(ours_np[:, j].std() - spread) < 0.05 * spread
        if not gaussian:
            assert np.abs(ours_np[:, j] - centre).max() <= s


def edited_oracle(env_id: str, env: MujocoBatchedEnv, params: dict[str, float]) -> gym.Env:
    """gymnasium's env with its model edited as M2TD3 and RRLS edit it: ``body_mass`` of the
    named bodies, the sliding friction of the default-friction geoms, then every geom's
    sliding friction times the scale."""
    g = oracle(env_id)
    m = g.model  # type: ignore[attr-defined]
    for key, body in env.MASSES.items():
        if key in params:
            m.body_mass[m.body(body).id] = params[key]
    if env.FRICTION:
        for gid in env._world_geoms:
            m.geom_friction[gid, 0] = params.get("worldfriction", env.params["worldfriction"])
        m.geom_friction[:, 0] *= params.get("friction_scale", 1.0)
    return g


PHYSICS = {
    "Hopper-v5": [{"worldfriction": 0.3, "torsomass": 1.0}, {"friction_scale": 2.5},
                  {"thighmass": 0.5, "footmass": 8.0, "legmass": 1.0}],
    "Walker2d-v5": [{"worldfriction": 2.5, "torsomass": 5.0}, {"friction_scale": 0.2},
                    {"leftfootmass": 0.3, "thighmass": 6.0}],
    "HalfCheetah-v5": [{"worldfriction": 0.1, "torsomass": 7.0}, {"friction_scale": 3.0},
                       {"backthighmass": 0.1, "forwardfootmass": 3.0}],
    "InvertedPendulum-v5": [{"polemass": 31.0}, {"cartmass": 1.0},
                            {"polemass": 1.0, "cartmass": 11.0}],
}


@pytest.mark.parametrize("env_id", IDS)
def test_per_copy_physics_match_an_edited_gymnasium_env(env_id: str) -> None:
    """One batch of rows with three physics, from states after 15 steps (feet on the floor):
    each row steps as gymnasium's env with that physics, and differently from nominal."""
    env = make(env_id)
    rng = np.random.default_rng(2)
    states = env.reset(9)
    for _ in range(15):
        states = env.step(states, torch.as_tensor(rng.uniform(-1, 1, (9, env.nu)))).next_states
    sets = PHYSICS[env_id]
    rows = torch.cat([env.with_physics(states[3 * k: 3 * k + 3], **p)
                      for k, p in enumerate(sets)])
    actions = torch.as_tensor(rng.uniform(-1, 1, (9, env.nu)))
    tr = env.step(rows, actions)
    nominal = env.step(states, actions)
    obs, obs0 = env.observe(tr.final_states).numpy(), env.observe(nominal.final_states).numpy()
    assert env.carries(tr.final_states)
    moved = 0
    for k, p in enumerate(sets):
        g = edited_oracle(env_id, env, p)
        for i in range(3 * k, 3 * k + 3):
            o, r, term = gym_step(g, rows[i].numpy(), actions[i].numpy(), env.nq,
                                  env.STATE_DIM)
            np.testing.assert_array_equal(obs[i], o)
            assert abs(float(tr.rewards[i]) - r) <= REWARD_TOL * max(1.0, abs(r))
            assert bool(tr.terminated[i]) == term
            moved += int(not np.array_equal(obs[i], obs0[i]))
        assert env.physics(tr.final_states[3 * k: 3 * k + 3])[next(iter(p))].eq(
            next(iter(p.values()))).all()
    assert moved >= 6


def test_hopper_worldfriction_below_the_body_geoms_changes_nothing() -> None:
    """A contact's friction is the larger of its geoms': Hopper's body geoms set 0.9 (the
    foot 2.0), so a floor friction anywhere in (0, 0.9] gives the same transitions, while
    friction_scale moves them (M2TD3's worldfriction range 0.1-3.0 acts above 0.9 only)."""
    env = make("Hopper-v5")
    rng = np.random.default_rng(3)
    states = env.reset(16)
    for _ in range(25):
        states = env.step(states, torch.as_tensor(rng.uniform(-1, 1, (16, 3)))).next_states
    actions = torch.as_tensor(rng.uniform(-1, 1, (16, 3)))
    low = env.step(env.with_physics(states, worldfriction=0.1), actions).final_states
    high = env.step(env.with_physics(states, worldfriction=0.9), actions).final_states
    scaled = env.step(env.with_physics(states, friction_scale=0.1), actions).final_states
    d = env.STATE_DIM
    assert torch.equal(low[:, :d], high[:, :d])
    assert not torch.equal(low[:, :d], scaled[:, :d])


@pytest.mark.parametrize("env_id", ["Hopper-v5", "InvertedPendulum-v5"])
def test_a_step_is_a_function_of_the_row(env_id: str) -> None:
    """Stored rows put back later, in another order and batch, step to the same successors
    bit for bit (the warm start is cleared), plain and carrying rows alike."""
    env = make(env_id)
    rng = np.random.default_rng(4)
    states = env.with_physics(env.reset(12), **PHYSICS[env_id][0])
    actions = torch.as_tensor(rng.uniform(-1, 1, (12, env.nu)))
    first = env.step(states, actions)
    for _ in range(5):  # the simulations run other rows in between
        env.step(env.reset(40), torch.zeros(40, env.nu, dtype=torch.float64))
    perm = torch.as_tensor(rng.permutation(12))
    again = env.step(states[perm], actions[perm])
    assert torch.equal(again.final_states, first.final_states[perm])
    assert torch.equal(again.rewards, first.rewards[perm])
    plain = env.step(env.without_physics(states), actions)  # nominal physics
    assert plain.final_states.shape[1] == env.STATE_DIM + 1


def test_plain_and_carrying_rows_agree_at_the_env_values() -> None:
    env = make("Hopper-v5", torsomass=2.0)
    assert env.params["torsomass"] == 2.0
    rows = env.reset(8)
    actions = torch.rand(8, 3, dtype=torch.float64) * 2 - 1
    plain = env.step(rows, actions)
    carrying = env.step(env.with_physics(rows), actions)
    d = env.STATE_DIM
    assert torch.equal(plain.final_states[:, :d], carrying.final_states[:, :d])
    assert torch.equal(carrying.final_states[:, d:-1],
                       env.with_physics(rows)[:, d:-1])


def test_protocol() -> None:
    env = make("Hopper-v5")
    assert isinstance(env, BatchedEnv) and isinstance(env, Perturbable)
    g = gym.make("Hopper-v5")
    assert env.observation_space == g.observation_space
    assert env.action_space == g.action_space
    assert env.nominal_params["torsomass"] == pytest.approx(3.6651914291880923)
    moved = env.perturbed(torsomass=1.0)
    assert moved.params["torsomass"] == 1.0 and env.params["torsomass"] != 1.0
    assert not MUJOCO["HalfCheetah-v5"].can_terminate


def test_randomize_draws_each_copy_from_the_box_at_every_reset() -> None:
    box = {"worldfriction": [0.1, 3.0], "torsomass": [0.1, 3.0]}
    env = make("Hopper-v5", randomize=box)
    rows = env.reset(4000)
    phys = env.physics(rows)
    for key, (lo, hi) in box.items():
        v = phys[key].numpy()
        assert lo <= v.min() and v.max() <= hi
        assert abs(v.mean() - (lo + hi) / 2) < 0.03 * (hi - lo)
        assert abs(v.std() - (hi - lo) / math.sqrt(12)) < 0.03 * (hi - lo)
    assert (phys["thighmass"] == env.params["thighmass"]).all()
    # an ended episode restarts with a fresh draw of its physics
    rows = rows[:64].clone()
    rows[:, -1] = 999.0
    tr = env.step(rows, torch.zeros(64, 3, dtype=torch.float64))
    assert (tr.next_states[:, -1] == 0).all()
    assert not torch.equal(env.physics(tr.next_states)["torsomass"],
                           env.physics(rows)["torsomass"])
    # perturbed copies (the evaluation's) do not randomise
    assert not env.perturbed().randomize


@pytest.mark.parametrize(("box", "match"), [
    ({"mass": [1, 2]}, "unknown parameter 'mass'; allowed: worldfriction"),
    ({"torsomass": [2, 1]}, "0 < low <= high"),
    ({"torsomass": [0, 1]}, "0 < low <= high"),
    ({"torsomass": 3.0}, r"must be \[low, high\]"),
    ({"torsomass": [1, 2, 3]}, r"must be \[low, high\]"),
])
def test_bad_boxes_raise_one_line(box: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match) as err:
        make("Hopper-v5", randomize=box)
    assert "\n" not in str(err.value)


def test_bad_parameters_and_kwargs_raise() -> None:
    with pytest.raises(ValueError, match=r"'torsomass' = -1\.0 is not allowed"):
        make("Hopper-v5", torsomass=-1.0)
    with pytest.raises(ValueError, match="unknown parameter 'worldfriction'"):
        BatchedInvertedPendulum(worldfriction=1.0)
    with pytest.raises(ValueError, match="unknown keyword argument 'xml_file'"):
        BatchedHopper(kwargs={"xml_file": "x.xml"})
    env = make("Hopper-v5")
    with pytest.raises(ValueError, match=r"allowed: \(2, 3\)"):
        env.step(env.reset(2), torch.zeros(2, 4))


def test_gymnasium_kwargs_are_followed() -> None:
    """``terminate_when_unhealthy=False`` never terminates; ``healthy_reward`` and
    ``ctrl_cost_weight`` move the reward as gymnasium's env with the same kwargs."""
    kw = {"terminate_when_unhealthy": False, "healthy_reward": 0.5, "ctrl_cost_weight": 0.1}
    env = make("Hopper-v5", kwargs=kw)
    g = gym.make("Hopper-v5", **kw).unwrapped
    g.reset(seed=0)
    rows = bound_rows(env, 16, np.random.default_rng(5))
    actions = torch.rand(16, 3, dtype=torch.float64)
    tr = env.step(rows, actions)
    assert not tr.terminated.any()
    for i in range(16):
        _, r, _ = gym_step(g, rows[i].numpy(), actions[i].numpy(), env.nq, env.STATE_DIM)
        assert abs(float(tr.rewards[i]) - r) <= REWARD_TOL


def test_grid_evaluation_reports_each_point_the_average_and_the_worst_case() -> None:
    """A 2-D friction x mass grid on Hopper: one batch of copies gives each point the
    returns of a separate env with that physics (episode for episode, greedy), and the
    summary is the mean of the points' means and the lowest one, where it is."""
    from robust_ac.evaluation.monte_carlo import nominal_returns
    from robust_ac.evaluation.perturbed import Grid, evaluate_grid
    from robust_ac.policies import GaussianPolicy

    env = make("Hopper-v5", max_episode_steps=40)
    torch.manual_seed(0)
    policy = GaussianPolicy(11, 3, hidden=(8,), low=[-1.0] * 3, high=[1.0] * 3)
    grid = Grid.of(friction_scale=[0.1, 3.0], torsomass=[0.1, 1.5, 3.0])
    res = evaluate_grid(env, policy, grid, episodes=3, seed=2)
    assert res.table().shape == (2, 3) and len(res.rows()) == 6
    from robust_ac.actions import FrozenPolicy

    for i, point in enumerate(grid.points):
        alone = env.perturbed(**point)
        greedy = FrozenPolicy(policy, alone).greedy  # type: ignore[arg-type]
        ret = nominal_returns(alone, greedy, 3, 40, torch.Generator().manual_seed(2))
        np.testing.assert_allclose(res.returns["greedy"][i], ret.numpy(), rtol=1e-12)
    summary = res.summary()
    means = res.returns["greedy"].mean(1)
    assert summary["average"] == pytest.approx(means.mean())
    assert summary["worst"] == means.min()
    assert summary["worst_point"] == grid.points[int(means.argmin())]
    assert len(set(means.round(9))) > 1  # the physics moved the returns


def test_env_configs_build_the_batched_envs() -> None:
    """env=<name> composes, validates and builds the batched env; env.randomize takes a box
    or a grid's; bad input is one line."""
    from hydra import compose, initialize_config_dir

    from robust_ac.config import ConfigError
    from robust_ac.envs import make as make_env
    from robust_ac.paths import CONFIG_DIR

    names = {"hopper": BatchedHopper, "inverted_pendulum": BatchedInvertedPendulum,
             "halfcheetah": MUJOCO["HalfCheetah-v5"], "walker2d": MUJOCO["Walker2d-v5"]}
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        for name, cls in names.items():
            cfg = compose("config", overrides=[f"env={name}"])
            assert cfg.algo.name == "robust_ppo" and cfg.env.family == "box"
            env = make_env(cfg.env, float(cfg.gamma), torch.Generator()).env
            assert type(env) is cls and env.gamma == 0.99 and env.max_episode_steps == 1000
        cfg = compose("config", overrides=["env=hopper", "env.randomize=hopper_friction_mass",
                                           "+env.params.thighmass=2.0"])
        env = make_env(cfg.env, 0.99, torch.Generator()).env
        assert env.randomize == {"worldfriction": (0.1, 3.0), "torsomass": (0.1, 3.0)}
        assert env.params["thighmass"] == 2.0
        for bad, match in [("env.randomize={mass:[1,2]}", "unknown parameter 'mass'"),
                           ("env.randomize=nosuch", "allowed: null"),
                           ("env.randomize=pendulum_m", "grid of factors"),
                           ("+env.kwargs.xml_file=a.xml", "unknown keyword argument")]:
            cfg = compose("config", overrides=["env=hopper", bad])
            with pytest.raises(ConfigError, match=match) as err:
                make_env(cfg.env, 0.99, torch.Generator())
            assert "\n" not in str(err.value)


@pytest.mark.slow
def test_train_then_perturb_over_a_2d_grid(tmp_path: Path) -> None:
    """A tiny robust PPO run on env=hopper, then ``python -m robust_ac.tools.perturb`` over
    M2TD3's friction x mass grid: the CSV has one row per point, the JSON the grid's average and
    worst case of those rows, and the heat map is a PNG; ``robust-ac-plot --perturb`` draws
    the CSV as a heat map whose title says the nominal torso mass lies outside the grid."""
    from hydra import compose, initialize_config_dir

    from robust_ac.figures import is_png
    from robust_ac.paths import CONFIG_DIR
    from robust_ac.tools.perturb import main as perturb_main
    from robust_ac.trainer import train

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[
            "env=hopper", "iterations=1", "algo.n_envs=4", "algo.n_steps=16",
            "algo.batch_size=32", "algo.n_epochs=1", "eval.episodes=2", "eval.starts=4",
            "eval.rollouts=2", "eval.candidates=4", "eval.max_steps=30", "progress=false"])
    train(cfg, tmp_path)
    perturb_main([f"run={tmp_path}", "grid=hopper_friction_mass", "episodes=2",
                  "worst_case=false", "max_steps=30"])
    stem = tmp_path / "perturb_worldfriction_torsomass"
    rows = list(csv.DictReader(stem.with_suffix(".csv").open()))
    record = json.loads(stem.with_suffix(".json").read_text())
    assert len(rows) == 121 and float(rows[0]["worldfriction"]) == 0.1
    assert float(rows[-1]["worldfriction"]) == 3.0 and float(rows[-1]["torsomass"]) == 3.0
    means = np.array([float(r["greedy_mean"]) for r in rows])
    assert record["summary"]["average"] == pytest.approx(means.mean())
    assert record["summary"]["worst"] == pytest.approx(means.min())
    assert is_png(stem.with_suffix(".png"))
    from robust_ac.tools.plot import plot

    out = tmp_path / "grid.png"
    _, _, panels = plot([tmp_path], out=out, perturb=[])
    assert is_png(out) and len(panels) == 1  # robust-ac-plot --perturb draws it: a heat map
    assert "torsomass 3.665) lies outside the grid" in panels[0].title
    assert "(R-contamination)" in panels[0].title
