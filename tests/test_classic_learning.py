"""Learning check on classic control (slow): the default CartPole run, shortened, plays
gymnasium's own CartPole-v1 well with its saved policy."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from robust_ac import load_policy
from robust_ac.cli import CONFIG_DIR
from robust_ac.trainer import train


def gym_returns(run_dir: Path, episodes: int, seed: int = 10_000) -> list[float]:
    """Undiscounted greedy returns on gymnasium's own env (``scripts/eval_gym.py``)."""
    policy = load_policy(run_dir)
    env = gym.make(policy.env_id)
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, done = 0.0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
    env.close()
    return returns


@pytest.mark.slow
def test_robust_ac_balances_cartpole(tmp_path: Path) -> None:
    """``python train.py env=cartpole R=0.05`` with its family's defaults (the clipped step
    and vine rollouts) for 60 of its 500 iterations: greedy return ≥ 475 over 20 episodes
    of gymnasium's CartPole-v1 (the uniform policy returns about 22)."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=cartpole", "R=0.05", "iterations=60",
                                           "progress=false", "eval.episodes=10",
                                           "eval.starts=16", "eval.candidates=16",
                                           "eval.rollouts=2"])
    train(cfg, tmp_path / "run")
    assert np.mean(gym_returns(tmp_path / "run", 20)) >= 475
