"""``scripts/sb3_mujoco.py``: the SB3 baseline on a MuJoCo env refuses a bad budget, and (with
stable-baselines3 installed) trains and scores on gymnasium's own env."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "sb3_mujoco.py"
HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None


def test_a_bad_budget_grid_or_model_exits_2() -> None:
    for extra in (("--steps", "0"), ("--episodes", "0"), ("--algo", "td3"), ("--grid", "nope"),
                  ("--env", "Ant-v5", "--grid", "hopper_friction_mass"),
                  ("--model", "no_such_model.zip")):
        proc = subprocess.run([sys.executable, str(SCRIPT), *extra], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 2, (extra, proc.stderr)


@pytest.mark.skipif(not HAS_SB3, reason="pip install -e '.[bench]' (stable-baselines3)")
def test_ppo_trains_and_scores_on_gymnasium(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--env", "InvertedPendulum-v5",
                           "--steps", "256", "--episodes", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["env_steps"] >= 256 and result["episodes"] == 2
    assert result["return_mean"] >= 1.0  # InvertedPendulum pays 1 a step before the end


@pytest.mark.skipif(not HAS_SB3, reason="pip install -e '.[bench]' (stable-baselines3)")
def test_a_saved_model_scores_the_same_over_the_grid(tmp_path: Path) -> None:
    """``--out`` saves the model; ``--model`` scores it again, over the grid too, and the
    numbers are the trained model's (the VecNormalize statistics travel with it)."""
    out = tmp_path / "r.json"
    grid = ["--grid", "inverted_pendulum_mass", "--grid-episodes", "2"]
    base = [sys.executable, str(SCRIPT), "--env", "InvertedPendulum-v5", "--episodes", "2",
            "--out", str(out), *grid]
    proc = subprocess.run([*base, "--steps", "256"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first = json.loads(out.read_text())
    assert len(first["grid"]) == 121 and first["grid_worst"] <= first["grid_average"]
    assert (tmp_path / "r.zip").is_file() and (tmp_path / "r.vecnormalize.pkl").is_file()
    proc = subprocess.run([*base, "--model", str(tmp_path / "r.zip")], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    again = json.loads(out.read_text())
    assert again == first  # the training's wall-clock kept from the record at --out
