"""A trained policy outside the trainer: robust_ac.load_policy and SB3's predict interface."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import SCRIPTS, load_script
from hydra import compose, initialize_config_dir

from robust_ac import load_policy
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

TINY_AC = ["algo.critic_steps=2", "algo.td_batch=8", "algo.pairs=8", "iterations=2",
           "log_every=2", "progress=false", "eval.episodes=4", "eval.rollouts=2",
           "eval.starts=4", "eval.candidates=4", "eval.max_steps=50"]


def _train(tmp_path: Path, *overrides: str) -> Path:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        algo = [] if any(o.startswith("algo=") for o in overrides) else ["algo=robust_ac"]
        cfg = compose("config", overrides=[*algo, *TINY_AC, *overrides])
    train(cfg, tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``trained(*overrides)``: the run dir of that config, trained once per module (the
    tests only read it)."""
    runs: dict[tuple[str, ...], Path] = {}

    def get(*overrides: str) -> Path:
        if overrides not in runs:
            runs[overrides] = _train(tmp_path_factory.mktemp("run"), *overrides)
        return runs[overrides]

    return get


@pytest.mark.parametrize("mean", ["linear", "tanh"])
def test_gaussian_policy_runs_on_gymnasiums_pendulum(tmp_path: Path, mean: str) -> None:
    run = _train(tmp_path, "env=pendulum", "algo=ac", "algo.pairs=8",
                 f"model.gaussian_mean={mean}")
    policy = load_policy(run)
    assert policy.policy.spec["mean"] == mean
    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action, _ = policy.predict(obs, deterministic=True)
        assert action.shape == (1,) and env.action_space.contains(action)
        obs, *_ = env.step(action)
    batch, _ = policy.predict(np.zeros((4, 3), dtype=np.float32), deterministic=False)
    assert batch.shape == (4, 1) and np.abs(batch).max() <= 2.0


@pytest.mark.parametrize("overrides", [["env=cartpole"], ["env=acrobot"],
                                       ["env=taxi"], ["env=taxi", "env.observation=features"]],
                         ids=["cartpole", "acrobot", "taxi-index", "taxi-features"])
def test_saved_policy_runs_on_gymnasiums_own_env(trained: Callable[..., Path],
                                               overrides: list[str]) -> None:
    run = trained(*overrides)
    policy = load_policy(run)
    env = gym.make(policy.env_id)
    obs, _ = env.reset(seed=0)
    total, steps = 0.0, 0
    for _ in range(30):
        action, state = policy.predict(obs, deterministic=True)
        assert state is None and env.action_space.contains(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, steps = total + float(reward), steps + 1
        if terminated or truncated:
            obs, _ = env.reset()
    batch = np.stack([env.observation_space.sample() for _ in range(5)])
    actions, _ = policy.predict(batch, deterministic=True)
    assert actions.shape == (5,)
    probs = policy.action_probs(batch)
    assert probs.shape == (5, env.action_space.n) and np.allclose(probs.sum(-1), 1.0)
    assert (actions == probs.argmax(-1)).all()


def test_loaded_policy_equals_the_trained_one(trained: Callable[..., Path]) -> None:
    """Same probabilities as the trainer's own policy table (Taxi, index observations)."""
    run = trained("env=taxi")
    table = np.load(run / "policy.npy")
    policy = load_policy(run)
    assert np.allclose(policy.action_probs(np.arange(500)), table, atol=1e-12)
    draws = [policy.predict(7, deterministic=False)[0] for _ in range(200)]
    assert set(np.unique(draws)) <= set(range(6))


def test_a_dir_without_a_policy_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no saved policy"):
        load_policy(tmp_path)


def test_cartpole_state_dict_round_trip(trained: Callable[..., Path]) -> None:
    run = trained("env=cartpole")
    payload = torch.load(run / "policy.pt", weights_only=False)
    assert payload["env_id"] == "CartPole-v1" and payload["spec"]["hidden"] == [64, 64]


@pytest.mark.parametrize(("overrides", "dtype"), [
    (["env=cartpole"], torch.float64), (["env=taxi"], torch.float64),
    (["env=pendulum", "algo=ac", "model.dtype=float32"], torch.float32),
    (["env=cartpole", "model.dtype=float32"], torch.float32)],
    ids=["cartpole", "taxi", "pendulum-float32", "cartpole-float32"])
def test_the_networks_dtype_is_the_configs_and_survives_saving(
        trained: Callable[..., Path], overrides: list[str], dtype: torch.dtype) -> None:
    """``model.dtype`` (float64 by default in the actor-critic's model files): the policy's
    parameters have it, and a loaded policy keeps it."""
    run = trained(*overrides)
    payload = torch.load(run / "policy.pt", weights_only=False)
    assert all(v.dtype == dtype for v in payload["state_dict"].values()
               if v.is_floating_point())
    loaded = load_policy(run)
    assert next(loaded.policy.parameters()).dtype == dtype
    assert payload["spec"]["dtype"] == str(dtype).removeprefix("torch.")


def test_eval_gym_scores_a_saved_policy_and_refuses_a_dir_without_one(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """scripts/eval_gym.py plays a saved policy on gymnasium's own env (its returns are
    FrozenLake's 0/1 rewards); a run dir without ``policy.pt`` is one line and exit 2."""
    eval_gym = load_script("eval_gym")
    run = _train(tmp_path / "run", "env=frozenlake")
    out = tmp_path / "scores.json"
    assert eval_gym.main([str(run), "--episodes", "3", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["runs"]
    assert rows[0]["episodes"] == 3 and 0.0 <= rows[0]["mean"] <= 1.0
    capsys.readouterr()
    (tmp_path / "empty").mkdir()
    assert eval_gym.main([str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds no saved policy" in err


def _saved_policy(path: Path) -> Path:
    """A small saved policy (CartPole's sizes, untrained) in ``path``, no training needed."""
    from robust_ac.policies import make_policy
    from robust_ac.policy_io import save_policy

    path.mkdir(parents=True, exist_ok=True)
    policy = make_policy("mlp", 4, 2, (8,), "tanh", torch.float64, index_input=False)
    save_policy(path / "policy.pt", policy, "CartPole-v1")
    return path


def _corrupt(run: Path, kind: str) -> None:
    """Make ``run``'s policy.pt ``kind`` of broken."""
    file = run / "policy.pt"
    if kind == "empty":
        file.write_bytes(b"")
    elif kind == "truncated":
        file.write_bytes(file.read_bytes()[: file.stat().st_size // 2])
    elif kind == "random":
        file.write_bytes(bytes(np.random.default_rng(0).integers(0, 256, 512, dtype=np.uint8)))
    elif kind == "text":
        file.write_text("this is not a policy\n")
    elif kind == "not_a_policy":  # a torch.save file of something else (a checkpoint)
        torch.save({"iteration": 3, "rng": {}}, file)
    elif kind == "weights_do_not_fit":
        payload = torch.load(file, weights_only=False)
        payload["spec"]["hidden"] = [16]
        torch.save(payload, file)


CORRUPT = {"empty": "the file is empty", "truncated": "truncated or damaged",
           "random": "bytes that torch.save did not write",
           "text": "bytes that torch.save did not write",
           "not_a_policy": "not a saved policy: no spec, state_dict, env_id, features",
           "weights_do_not_fit": "its spec and weights do not fit"}


@pytest.mark.parametrize("kind", sorted(CORRUPT))
def test_a_corrupt_policy_is_one_line_naming_the_file_the_reason_and_the_fix(
        tmp_path: Path, kind: str) -> None:
    """An empty, truncated, random, text or foreign ``policy.pt``: a ``PolicyError`` (a
    ``ConfigError``: the tools print it as one line, exit 2), not pickle's or torch's own."""
    from robust_ac.config import ConfigError
    from robust_ac.policy_io import PolicyError

    run = _saved_policy(tmp_path / "run")
    load_policy(run)  # intact: loads
    _corrupt(run, kind)
    with pytest.raises(PolicyError) as info:
        load_policy(run)
    message = str(info.value)
    assert isinstance(info.value, ConfigError) and "\n" not in message, message
    assert message.startswith(f"policy {run / 'policy.pt'} is unreadable ("), message
    assert CORRUPT[kind] in message, message
    assert message.endswith("retrain the run, or point at another run dir"), message


def test_eval_gym_refuses_a_corrupt_policy_in_one_line(tmp_path: Path) -> None:
    """scripts/eval_gym.py on a run dir whose policy.pt is truncated: one line, exit 2."""
    run = _saved_policy(tmp_path / "run")
    _corrupt(run, "truncated")
    proc = subprocess.run([sys.executable, str(SCRIPTS / "eval_gym.py"), str(run)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"eval_gym: policy {run / 'policy.pt'} is unreadable ("), lines
    assert "retrain the run" in lines[0]


def test_perturb_refuses_a_corrupt_policy_in_one_line(tmp_path: Path) -> None:
    """robust-ac-perturb (``python -m robust_ac.tools.perturb``) on a CartPole run dir whose
    policy.pt is empty: one line naming the file and the fix, exit 2."""
    from omegaconf import OmegaConf

    run = _saved_policy(tmp_path / "run")
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=cartpole", "algo=robust_ac"])
    (run / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    _corrupt(run, "empty")
    proc = subprocess.run([sys.executable, "-m", "robust_ac.tools.perturb", f"run={run}",
                           "param=length", "values=[1]"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"policy {run / 'policy.pt'} is unreadable (the file is empty)" in lines[0], lines
    assert "retrain the run, or point at another run dir" in lines[0]
