"""Learning check on classic control (slow): the default CartPole run, shortened, plays
gymnasium's own CartPole-v1 well with its saved policy."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

EVAL_GYM = Path(__file__).resolve().parents[1] / "scripts" / "eval_gym.py"


def gym_returns(run_dir: Path, episodes: int) -> list[float]:
    """Greedy returns on gymnasium's own env, by ``scripts/eval_gym.py``."""
    spec = importlib.util.spec_from_file_location("eval_gym", EVAL_GYM)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.episode_returns(run_dir, episodes, seed=10_000)


@pytest.mark.slow
def test_robust_ac_balances_cartpole(tmp_path: Path) -> None:
    """``python train.py env=cartpole R=0.05`` with its family's defaults (the clipped step
    and vine rollouts) for 60 of its 500 iterations: greedy return ≥ 475 over 20 episodes
    of gymnasium's CartPole-v1 (the uniform policy returns about 22)."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=cartpole", "algo=robust_ac", "R=0.05",
                                           "iterations=60",
                                           "progress=false", "eval.episodes=10",
                                           "eval.starts=16", "eval.candidates=16",
                                           "eval.rollouts=2"])
    train(cfg, tmp_path / "run")
    assert np.mean(gym_returns(tmp_path / "run", 20)) >= 475
