"""``scripts/study_mujoco.py``: its methods and their overrides, the table it writes, and
(slow) the quick study end to end with the common-candidate worst-case J, cached on a second
call."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "study_mujoco.py"


def _args(**kw: object) -> argparse.Namespace:
    base = {"radii": [0.01, 0.05], "no_discount_check": False, "grid": "hopper_friction_mass",
            "sac": False, "sac_iterations": 1500, "seeds": [0, 1, 2], "sac_seeds": None}
    base.update(kw)
    return argparse.Namespace(**base)


def test_the_methods_and_the_discount_check() -> None:
    m = load_script("study_mujoco")
    methods = m.methods(_args(), gamma=0.99)
    assert list(methods) == ["ppo", "robust_ppo_R0.01", "robust_ppo_R0.05", "ppo_gamma0.9801",
                             "ppo_gamma0.9405", "ppo_dr"]
    assert methods["ppo"] == ["algo=ppo", "R=0.05"]  # R: the logged worst-case J's radius
    assert "env.gamma=0.9405" in methods["ppo_gamma0.9405"]  # γ(1 - R) at γ = 0.99, R = 0.05
    assert "env.randomize=hopper_friction_mass" in methods["ppo_dr"]
    with_sac = m.methods(_args(sac=True, no_discount_check=True), gamma=0.99)
    assert not any(k.startswith("ppo_gamma") for k in with_sac)
    assert with_sac["robust_sac_R0.05"] == ["algo=robust_sac", "R=0.05", "iterations=1500"]
    assert "sac" in with_sac
    assert m.seeds_of(_args(), "sac") == [0, 1, 2]
    assert m.seeds_of(_args(sac_seeds=[0]), "sac") == [0]
    assert m.seeds_of(_args(sac_seeds=[0]), "robust_sac_R0.05") == [0, 1, 2]


def test_the_table_takes_medians_over_seeds() -> None:
    m = load_script("study_mujoco")
    run = {"env_steps": 1000, "axes": {}, "grid": []}
    rows = {"ppo": [dict(run, **{"return": r, "wall_s": w, "grid_average": a,
                                 "grid_worst": b})
                    for r, w, a, b in [(1.0, 10, 5.0, 1.0), (3.0, 30, 7.0, 2.0),
                                       (2.0, 20, 6.0, 9.0)]],
            "sb3_ppo": [{"return": 4.0, "env_steps": 1000, "wall_s": 50}]}
    lines = m.table(rows).splitlines()
    assert lines[2] == "| ppo | 1.0, 3.0, 2.0 | 2.0 | 1,000 | 10-30 s | 6.0 | 2.0 |"
    assert lines[3] == "| sb3_ppo | 4.0 | 4.0 | 1,000 | 50 s | - | - |"
    for r, J in zip(rows["ppo"], (0.5, -1.0, 2.0), strict=True):  # with --worst-case
        r["worst_case_J"] = J
    lines = m.table(rows).splitlines()
    assert lines[0].endswith("| grid worst | worst-case J |") and lines[1].count("|") == 9
    assert lines[2].endswith("| 6.0 | 2.0 | 0.50 |")
    assert lines[3].endswith("| - | - | - |")


def test_bad_arguments_exit_2(tmp_path: Path) -> None:
    for extra in (("--env", "cartpole"), ("--grid", "nope"), ("--radii", "0")):
        proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path), *extra],
                              capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert proc.returncode == 2 and "error:" in proc.stderr, (extra, proc.stderr)
    assert not any(tmp_path.iterdir())  # nothing trained or written


@pytest.mark.slow
def test_the_quick_study_end_to_end_and_cached(tmp_path: Path) -> None:
    def call() -> tuple[subprocess.CompletedProcess[str], float]:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--worst-case",
                               "--out", str(tmp_path)],
                              capture_output=True, text=True, timeout=600, cwd=ROOT)
        return proc, time.perf_counter() - t0

    proc, first = call()
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    rows = json.loads((tmp_path / "results.json").read_text())
    assert set(rows) == {"ppo", "robust_ppo_R0.05", "ppo_gamma0.9405", "ppo_dr"}
    for runs in rows.values():
        (r,) = runs
        assert len(r["grid"]) == 121 and r["grid_worst"] <= r["grid_average"]
        assert r["env_steps"] == 2 * 32 * 256 and r["return"] > 0
        assert r["worst_case_J"] > 0  # Hopper: every value >= 0, nature's worst is ⊥
    cached = json.loads((tmp_path / "worst_case_R0.05.json").read_text())
    assert cached["runs"]["ppo"] == ["hopper_ppo_s0"]
    assert (tmp_path / "hopper_friction_mass.png").stat().st_size > 0
    assert "| robust_ppo_R0.05 |" in (tmp_path / "results.md").read_text()
    proc, second = call()  # everything cached: nothing trained or scored again
    assert proc.returncode == 0 and "+ " not in proc.stdout and second < first


def test_the_sb3_baselines_are_read_from_their_cache(tmp_path: Path) -> None:
    m = load_script("study_mujoco")
    for algo, ret in (("ppo", 2.0), ("sac", 3.0)):
        (tmp_path / f"sb3_{algo}_s0.json").write_text(json.dumps(
            {"return_mean": ret, "env_steps": 300_000, "wall_s": 9.0}))
        got = m.sb3(tmp_path, "Hopper-v5", 0, 300_000, 50, algo)  # cached: nothing is run
        assert got == {"return": ret, "env_steps": 300_000, "wall_s": 9.0}
    grid = {"grid_name": "hopper_friction_mass", "grid_average": 1.5, "grid_worst": 0.5,
            "axes": {"a": [0.0, 1.0]}, "grid": [0.5, 2.5]}
    (tmp_path / "sb3_ppo_s0.json").write_text(json.dumps(
        {"return_mean": 2.0, "env_steps": 300_000, "wall_s": 9.0, **grid}))
    got = m.sb3(tmp_path, "Hopper-v5", 0, 300_000, 50, "ppo", "hopper_friction_mass", 10)
    assert got["grid"] == [0.5, 2.5] and got["grid_worst"] == 0.5
