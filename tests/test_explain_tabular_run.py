"""scripts/explain_tabular_run.py: the final policy and critic of a run against the exact Q^π."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch
from conftest import load_script
from hydra import compose, initialize_config_dir

from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train


def _script() -> ModuleType:
    return load_script("explain_tabular_run")


def _run(tmp_path: Path, *overrides: str) -> Path:
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["env=garnet", "env.n_states=6",
                                                       "env.n_actions=3", "R=0.2",
                                                       "progress=false", *overrides])
    train(cfg, tmp_path)
    return tmp_path


def _numpy_robust_q(P: np.ndarray, r: np.ndarray, gamma: float, R: float,
                    pi: np.ndarray) -> np.ndarray:
    """Q^π under R-contamination by iterating its Bellman operator (no termination)."""
    Q = np.zeros_like(r)
    for _ in range(3000):
        V = (pi * Q).sum(-1)
        Q = r + gamma * ((1 - R) * P @ V + R * V.min())
    return Q


def _critic_q(run: Path) -> np.ndarray:
    """The run's final critic as a (n, A) table (the library's reader, tested elsewhere)."""
    from robust_ac.actions import critic_table
    from robust_ac.build import build
    from robust_ac.checkpoint import CHECKPOINT, load_checkpoint
    from robust_ac.trainer import load_run_config

    built = build(load_run_config(run))
    built.algorithm.load_state_dict(load_checkpoint(run / CHECKPOINT)["algorithm"])
    with torch.no_grad():
        return critic_table(built.algorithm.critic, built.env).double().numpy()


def test_explanation_against_numpy(tmp_path: Path) -> None:
    """The improvable states are those where π is not greedy for its own exact robust Q
    (numpy, from the run's ``policy.npy`` and ``mdp.npz``); the critic's and the stuck
    states are subsets of them; the sup error is non-negative; the start states' ratio is the
    median of the critic's error over the exact actions' spread."""
    study = _script()
    run = _run(tmp_path, "algo=robust_ac", "iterations=3")
    e = study.explain(run)
    mdp = np.load(run / "mdp.npz")
    pi = np.load(run / "policy.npy")
    Q = _numpy_robust_q(mdp["P"], mdp["r"], float(mdp["gamma"]), 0.2, pi)
    V = (pi * Q).sum(-1)
    gain = Q.max(-1) - V
    assert e.improvable == np.flatnonzero(gain > 1e-3 * np.abs(V).max()).tolist()
    assert e.improvable  # three iterations leave something to improve
    assert set(e.critic_right) <= set(e.improvable) and set(e.stuck) <= set(e.improvable)
    assert e.n_states == 6 and e.critic_sup_error >= 0.0
    Q_run = _critic_q(run)
    start = (mdp["rho"] > 0) & (Q.max(-1) > Q.min(-1))
    ratio = np.abs(Q_run - Q).max(-1)[start] / (Q.max(-1) - Q.min(-1))[start]
    assert e.start_error_over_spread == pytest.approx(float(np.median(ratio)), rel=1e-6)
    assert study.main([str(run)]) == 0


def test_a_model_based_run_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _script()
    run = _run(tmp_path, "algo=rpg", "iterations=2")
    assert study.main([str(run)]) == 2
    assert "not a tabular actor-critic run" in capsys.readouterr().err
