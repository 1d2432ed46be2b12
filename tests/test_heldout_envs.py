"""The held-out suite (tests/heldout_envs.py): every env passes gymnasium's env checker and
trains two tiny iterations through the real train.py, the way a user's env runs
(``env=gym`` / ``env=gym_box`` with ``env.name=heldout_envs:<Id>``, tests/ on PYTHONPATH)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import heldout_envs
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from heldout_envs import SUITE

REPO = Path(__file__).resolve().parents[1]
TINY = ["algo=ppo", "iterations=2", "log_every=2", "algo.n_envs=4", "algo.n_steps=16",
        "algo.batch_size=32", "algo.n_epochs=1", "eval.episodes=2", "eval.rollouts=1",
        "eval.starts=2", "eval.candidates=2", "eval.max_steps=20", "eval.tail=0.5",
        "progress=false"]
Result = tuple[Path, subprocess.CompletedProcess[str]]


def test_the_suite_covers_what_it_claims() -> None:
    assert len(SUITE) >= 8
    kinds = {config for _, _, config in SUITE.values()}
    assert kinds == {"gym", "gym_box"}
    for env_id, (cls, steps, config) in SUITE.items():
        env = gym.make(env_id)
        assert env.spec is not None and env.spec.max_episode_steps == steps
        assert isinstance(env.unwrapped, cls)
        box = isinstance(env.action_space, gym.spaces.Box)
        assert box == (config == "gym_box"), env_id
    high = gym.make("heldout/Altitude-v0").reset(seed=0)[0]
    assert abs(float(high[0])) > 999.0  # one observation in the thousands


@pytest.mark.parametrize("env_id", list(SUITE))
def test_env_checker_and_restorable_state(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. an asymmetric Box: advice, not an error
        check_env(env, skip_render_check=True)
    env.reset(seed=1)
    state = env.state.copy()
    action = env.action_space.sample()
    env.np_random = np.random.default_rng(7)
    first = env.step(action)
    env.state = state.copy()  # put back: the step depends on `state` (and np_random) only
    env.np_random = np.random.default_rng(7)
    second = env.step(action)
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1:3] == second[1:3]
    assert env.state.dtype == np.float64


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Result]:
    """Trains an env of the suite for two iterations through train.py (once per env)."""
    base = tmp_path_factory.mktemp("heldout")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(heldout_envs.__file__).parent), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    done: dict[str, Result] = {}

    def run(env_id: str) -> Result:
        if env_id not in done:
            run_dir = base / env_id.replace("/", "_")
            args = [f"env={SUITE[env_id][2]}", f"env.name=heldout_envs:{env_id}", *TINY,
                    f"hydra.run.dir={run_dir}"]
            proc = subprocess.run([sys.executable, str(REPO / "train.py"), *args], cwd=base,
                                  env=env, capture_output=True, text=True, timeout=300,
                                  check=False)
            done[env_id] = run_dir, proc
        return done[env_id]

    return run


# one Discrete and one Box env in the default run (each train.py start costs seconds); the
# whole suite with -m slow
FAST = {next(i for i in SUITE if SUITE[i][2] == "gym"), next(i for i in SUITE
                                                           if SUITE[i][2] == "gym_box")}


@pytest.mark.parametrize("env_id", [e if e in FAST else pytest.param(e, marks=pytest.mark.slow)
                                    for e in SUITE])
def test_two_iterations_through_train_py(runs, env_id: str) -> None:
    run_dir, proc = runs(env_id)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == f"heldout_envs:{env_id}"
    assert np.isfinite(summary["greedy_return_mean"])
    assert (run_dir / "policy.pt").exists()
