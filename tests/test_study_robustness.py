"""``scripts/study_robustness.py``: the quick study end to end (and cached on a second call; a
slow test: it trains every method on both envs), and, fast, its jobs, arguments and the SB3
policy export every evaluation of PPO goes through."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from conftest import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "study_robustness.py"
HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None


def _module() -> ModuleType:
    return load_script("study_robustness")


def _call(out: Path, *extra: str) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=600)
    return proc, time.perf_counter() - t0


def test_the_jobs_and_their_keys() -> None:
    m = _module()
    jobs = m.study_jobs({"cartpole": 2, "pendulum": 2},
                        {"cartpole": [0.1, 0.2], "pendulum": [0.1, 0.2]}, ppo=True,
                        discount_check=True)
    keys = [j.key for j in jobs]
    assert keys[0].startswith("pendulum/")  # the slow family first
    assert len(keys) == len(set(keys))
    # per seed: ac, 2 radii, ppo on both envs; the discount check on CartPole only
    assert len(jobs) == 2 * (4 + 4 + 2)
    assert "cartpole/ac_g0.891_s1" in keys and "cartpole/robust_ac_R0.2_s0" in keys
    assert not any(k.startswith("pendulum/ac_g") for k in keys)
    check = next(j for j in jobs if j.gamma is not None)
    assert "env.gamma=0.891" in check.overrides(False) or "env.gamma=0.792" in \
        check.overrides(False)
    assert math.isclose(m.discount_check_gamma(0.05), 0.9405)
    assert [j.seed for j in jobs][:5] == [0] * 5  # seed by seed
    envs = ["cartpole", "pendulum"]
    fewer = m.study_jobs(m.parse_seeds("cartpole=2,pendulum=1", envs),
                         m.parse_radii("pendulum=0.1,cartpole=0.1", envs), ppo=False,
                         discount_check=False)
    assert sorted(j.key for j in fewer) == sorted([
        "pendulum/ac_s0", "pendulum/robust_ac_R0.1_s0", "cartpole/ac_s0",
        "cartpole/robust_ac_R0.1_s0", "cartpole/ac_s1", "cartpole/robust_ac_R0.1_s1"])
    assert m.parse_radii("cartpole=0.05/0.2,pendulum=0.1", envs) == {
        "cartpole": [0.05, 0.2], "pendulum": [0.1]}
    assert m.parse_radii("0.1,0.2", envs) == {"cartpole": [0.1, 0.2], "pendulum": [0.1, 0.2]}


def test_the_new_learners_jobs() -> None:
    """--learner ppo / sac: the pair's algos, the discount check on every env of the pair."""
    m = _module()
    jobs = m.study_jobs({"cartpole": 1, "pendulum": 1},
                        {"cartpole": [0.05], "pendulum": [0.2]}, ppo=True,
                        discount_check=True, learner="ppo")
    assert sorted(j.key for j in jobs) == sorted([
        "pendulum/ppo_s0", "pendulum/robust_ppo_R0.2_s0", "pendulum/sb3_ppo_s0",
        "pendulum/ppo_g0.792_s0", "cartpole/ppo_s0", "cartpole/robust_ppo_R0.05_s0",
        "cartpole/sb3_ppo_s0", "cartpole/ppo_g0.9405_s0"])
    check = next(j for j in jobs if j.key == "pendulum/ppo_g0.792_s0")
    assert {"algo=ppo", "env.gamma=0.792", *m.LEARNER_EVAL} <= set(check.overrides(False))
    assert next(j for j in jobs if j.robust).label == "robust_ppo R = 0.2"
    sac = m.study_jobs({"pendulum": 1}, {"pendulum": [0.1]}, ppo=False, discount_check=True,
                       learner="sac")
    assert [j.label for j in sac] == ["sac", "robust_sac R = 0.1", "sac at γ = 0.891"]
    alg4 = m.study_jobs({"pendulum": 1}, {"pendulum": [0.1]}, ppo=False,
                        discount_check=True)
    assert not any(set(m.LEARNER_EVAL) & set(j.overrides(False)) for j in alg4)


@pytest.mark.slow
def test_quick_sac_study(tmp_path: Path) -> None:
    first, _ = _call(tmp_path / "sac", "--learner", "sac", "--no-ppo")
    assert first.returncode == 0, first.stderr[-3000:]
    runs = json.loads((tmp_path / "sac" / "results.json").read_text())["runs"]
    assert {r["label"] for r in runs} == {"sac", "robust_sac R = 0.05", "robust_sac R = 0.1",
                                          "robust_sac R = 0.2", "sac at γ = 0.9405",
                                          "sac at γ = 0.891", "sac at γ = 0.792"}
    text = (tmp_path / "sac" / "results.md").read_text()
    assert "robust_sac at (0.99, R): return" in text


@pytest.mark.slow
def test_quick_study_runs_every_method_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "study"
    extra = () if HAS_SB3 else ("--no-ppo",)
    first, _ = _call(out, *extra)
    assert first.returncode == 0, first.stderr[-3000:]
    data = json.loads((out / "results.json").read_text())
    runs = data["runs"]
    labels = {r["label"] for r in runs}
    assert {"ac", "robust_ac R = 0.05", "robust_ac R = 0.2", "ac at γ = 0.891"} <= labels
    assert ("SB3 PPO (RL Zoo)" in labels) == HAS_SB3
    for r in runs:
        assert math.isfinite(r["gym_mean"]), r
        assert all(math.isfinite(v["J"]) for v in r["worst_case"].values()), r
        params = ("m", "l") if r["env"] == "Pendulum-v1" else ("length", "masspole", "force_mag")
        assert set(r["perturb"]) == set(params)
    for name in ("perturb_cartpole_length", "perturb_pendulum_m"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    text = (out / "results.md").read_text()
    assert "#### CartPole-v1" in text and "#### Pendulum-v1" in text
    assert "The discount check" in text
    second, _ = _call(out, *extra)
    assert second.returncode == 0, second.stderr[-3000:]
    assert all(r["cached"] for r in json.loads((out / "results.json").read_text())["runs"])


def test_bad_arguments_exit_2(tmp_path: Path) -> None:
    for extra in (("--envs", "hopper"), ("--learner", "sac", "--envs", "cartpole"),
                  ("--learner", "td3"), ("--radii", "0.1,2"), ("--seeds", "0"),
                  ("--seeds", "hopper=3"), ("--seeds", "cartpole=x"),
                  ("--radii", "pendulum=0.1/1.5")):
        proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path), *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (extra, proc.stderr)


@pytest.mark.skipif(not HAS_SB3, reason="pip install -e '.[bench]' (stable-baselines3)")
@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_an_exported_sb3_policy_acts_as_sb3_predicts(env_id: str, tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    from robust_ac.policy_io import POLICY_FILE, load_policy, save_policy

    kwargs = {"use_sde": True} if env_id == "Pendulum-v1" else {}
    model = PPO("MlpPolicy", gym.make(env_id), seed=3, device="cpu", n_steps=64,
                batch_size=32, n_epochs=2, **kwargs)
    model.learn(total_timesteps=128)  # weights away from their initial values
    save_policy(tmp_path / POLICY_FILE, _module().export_sb3_policy(model, env_id), env_id)
    loaded = load_policy(tmp_path)
    obs = np.stack([model.observation_space.sample() for _ in range(256)]).astype(np.float32)
    if env_id == "Pendulum-v1":  # actions of the mean near and beyond the Box's edges
        obs *= np.float32(3.0)
    ours, _ = loaded.predict(obs, deterministic=True)
    theirs, _ = model.predict(obs, deterministic=True)
    if env_id == "CartPole-v1":
        assert np.array_equal(np.asarray(ours), np.asarray(theirs))
    else:
        np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-5)


def test_reproduce_classic_is_the_study() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce.py"), "classic",
                           "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "robustness study" in proc.stdout and "--seeds" in proc.stdout


def test_env_steps_is_the_runs_total(tmp_path: Path) -> None:
    """The summary's env steps: the mean logged per-iteration ``charts/env_steps`` times the
    run's iterations (metrics.csv logs every log_every-th iteration), not the last row."""
    (tmp_path / "metrics.csv").write_text(
        "iteration,charts/env_steps,robust/worst_case_J\n0,100,\n10,300,\n20,,5.0\n")
    assert _module().env_steps(tmp_path, 30) == 6000
    assert _module().env_steps(tmp_path / "missing", 30) is None
