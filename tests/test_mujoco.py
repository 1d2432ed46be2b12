"""gymnasium's MuJoCo envs on the slow path (the optional extra ``[mujoco]``), against
gymnasium's own env: the same (qpos, qvel) states give the same transitions, a restored state
follows the env's trajectory, and train.py runs on InvertedPendulum-v5."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("mujoco")
pytest.importorskip("gymnasium.envs.mujoco")  # also needs imageio

import gymnasium as gym

from robust_ac.envs import make
from robust_ac.envs.gym_adapter import GymBatchedEnv, RestoreError
from robust_ac.envs.mujoco_state import MujocoState
from robust_ac.envs.protocol import BatchedEnv

REPO = Path(__file__).resolve().parents[1]
ID = "InvertedPendulum-v5"
TOL = {"rtol": 1e-12, "atol": 1e-12}


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield


def oracle() -> gym.Env:
    """gymnasium's own env, unwrapped (no time limit of its own: the clock is ours)."""
    env = gym.make(ID).unwrapped
    env.reset(seed=123)
    return env


def random_rows(n: int, rng: np.random.Generator) -> np.ndarray:
    """(qpos, qvel, clock) rows: carts anywhere on the rail, a third at its ends (the joint
    limits); angles within 0.3 rad, half of them within 0.15..0.25 of upright (around the
    termination bound 0.2); clocks near the time limit 1000."""
    slider = rng.uniform(-1, 1, n)
    ends = rng.random(n) < 1 / 3
    slider[ends] = np.sign(slider[ends]) * rng.uniform(0.97, 1.0, ends.sum())
    angle = rng.uniform(-0.3, 0.3, n)
    near = rng.random(n) < 0.5
    angle[near] = rng.choice([-1, 1], near.sum()) * rng.uniform(0.15, 0.25, near.sum())
    qvel = rng.uniform(-3, 3, (n, 2))
    clock = rng.integers(990, 1000, n)
    return np.column_stack([slider, angle, qvel, clock]).astype(np.float64)


def test_mujoco_env_is_restored_through_qpos_qvel() -> None:
    env = GymBatchedEnv(ID, generator=torch.Generator().manual_seed(0))
    assert isinstance(env, BatchedEnv) and isinstance(env._access, MujocoState)
    assert env.state_dim == 4 and env.obs_dim == 4 and env.can_terminate
    assert env.max_episode_steps == 1000 and env.action_space.shape == (1,)


def test_steps_agree_with_gymnasium() -> None:
    """400 random (state, action) pairs: next states, rewards, terminations, truncations and
    observations as gymnasium's env put in the same state with its own set_state."""
    rng = np.random.default_rng(0)
    n = 400
    rows = random_rows(n, rng)
    actions = rng.uniform(-4, 4, (n, 1))  # beyond the control range too (MuJoCo clamps)
    env = GymBatchedEnv(ID, generator=torch.Generator().manual_seed(0))
    got = env.step(torch.as_tensor(rows), torch.as_tensor(actions))
    ref = oracle()
    want_state, want_obs = np.zeros((n, 4)), np.zeros((n, 4))
    want_r, want_term = np.zeros(n), np.zeros(n, dtype=bool)
    for i in range(n):
        ref.set_state(rows[i, :2], rows[i, 2:4])
        obs, reward, term, _, _ = ref.step(actions[i])
        want_state[i] = np.concatenate([ref.data.qpos, ref.data.qvel])
        want_obs[i], want_r[i], want_term[i] = obs, reward, term
    torch.testing.assert_close(got.final_states[:, :4], torch.as_tensor(want_state), **TOL)
    assert torch.equal(got.final_states[:, 4], torch.as_tensor(rows[:, 4] + 1))
    torch.testing.assert_close(got.rewards, torch.as_tensor(want_r), rtol=0, atol=0)
    assert got.terminated.tolist() == want_term.tolist()
    assert 50 < want_term.sum() < n - 50  # both sides of the bound are exercised
    at_limit = (rows[:, 4] + 1 >= 1000) & ~want_term
    assert got.truncated.tolist() == at_limit.tolist() and at_limit.any()
    torch.testing.assert_close(env.observe(got.final_states), torch.as_tensor(want_obs),
                               **TOL)
    live = ~(got.terminated | got.truncated)
    assert torch.equal(got.next_states[live], got.final_states[live])
    assert (got.next_states[~live, 4] == 0).all()


def test_restored_states_follow_the_env_trajectory() -> None:
    """gymnasium's env (wrapped, as gym.make gives it) plays 300 steps with resets; every
    visited state, restored in the adapter, steps to the env's next state, reward and end."""
    rng = np.random.default_rng(1)
    real = gym.make(ID)
    obs, _ = real.reset(seed=5)
    rows, acts, nxt, rewards, ends = [], [], [], [], []
    clock = 0
    for _ in range(300):
        a = rng.uniform(-3, 3, (1,)).astype(np.float32)
        u = real.unwrapped
        rows.append([*u.data.qpos, *u.data.qvel, clock])
        assert np.array_equal(obs, rows[-1][:4])  # InvertedPendulum observes qpos, qvel
        obs, r, term, trunc, _ = real.step(a)
        acts.append(a.astype(np.float64))
        nxt.append(obs)
        rewards.append(r)
        ends.append(term)
        clock += 1
        if term or trunc:
            obs, _ = real.reset()
            clock = 0
    assert 5 < sum(ends) < 100
    env = GymBatchedEnv(ID)
    got = env.step(torch.as_tensor(np.array(rows)), torch.as_tensor(np.array(acts)))
    torch.testing.assert_close(got.final_states[:, :4], torch.as_tensor(np.array(nxt)), **TOL)
    torch.testing.assert_close(got.rewards, torch.as_tensor(rewards, dtype=torch.float64))
    assert got.terminated.tolist() == ends
    # stepping a restored row again gives the same answer (no state carried between rows)
    again = env.step(torch.as_tensor(np.array(rows)), torch.as_tensor(np.array(acts)))
    assert torch.equal(again.final_states, got.final_states)


def test_reset_is_the_env_reset() -> None:
    env = GymBatchedEnv(ID, generator=torch.Generator().manual_seed(3))
    seeds = torch.randint(0, 2**31 - 1, (20,), generator=torch.Generator().manual_seed(3))
    s = env.reset(20)
    assert s.shape == (20, 5) and (s[:, 4] == 0).all()
    ref = gym.make(ID)
    for row, seed in zip(s, seeds.tolist(), strict=True):
        obs, _ = ref.reset(seed=seed)
        assert torch.equal(row[:4], torch.as_tensor(obs))


def test_make_from_config() -> None:
    cfg = type("Cfg", (), {"kind": "gym", "name": ID, "kwargs": {}})()
    built = make(cfg, 0.99, torch.Generator().manual_seed(0))
    assert isinstance(built.env, GymBatchedEnv) and built.mdp is None


def test_actuator_activations_are_refused(tmp_path: Path) -> None:
    """qpos, qvel is not the whole state of a model with activations: one clear error."""
    import gymnasium.envs.mujoco as gm

    xml = (Path(gm.__file__).parent / "assets" / "inverted_pendulum.xml").read_text()
    xml = xml.replace('<motor ctrllimited="true"',
                      '<general dyntype="filter" dynprm="0.1" ctrllimited="true"')
    path = tmp_path / "pendulum_with_activation.xml"
    path.write_text(xml)
    with pytest.raises(RestoreError, match=r"1 actuator activations \(model.na > 0\)"):
        GymBatchedEnv(ID, xml_file=str(path))


@pytest.mark.slow  # train.py end to end (test_gym_envs_cli keeps env=gym's CLI run fast)
def test_train_py_runs(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, str(REPO / "train.py"), "env=gym", f"env.name={ID}", "algo=robust_ac",
         "iterations=2",
         "log_every=2", "algo.critic_steps=2", "algo.td_batch=4", "algo.pairs=4",
         "eval.episodes=2", "eval.starts=2", "eval.candidates=2", "eval.rollouts=1",
         "eval.max_steps=50", "progress=false", f"hydra.run.dir={run_dir}"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == ID and np.isfinite(summary["worst_case_J"])
