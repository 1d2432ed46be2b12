"""scripts/eval_gym.py groups its runs by method (algo, train R) with the seeds as the band.

Two methods x two seeds of a tiny FrozenLake run, trained once; the per-run returns are
replaced by known numbers for the grouping checks, and one run is played for real through
the command line.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCRIPTS, load_script
from hydra import compose, initialize_config_dir

from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

TINY = ["env=frozenlake", "algo.critic_steps=2", "algo.td_batch=8", "algo.pairs=8",
        "iterations=2", "log_every=2", "progress=false"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], Path]:
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for algo in ("robust_ac", "ac"):
        for seed in (0, 1):
            with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
                cfg = compose("config", overrides=[*TINY, f"algo={algo}", f"seed={seed}"])
            out[algo, seed] = root / f"{algo}_s{seed}"
            train(cfg, out[algo, seed])
    return out


# known per-run returns: the median of two seeds is their mean, the band their min and max
RETURNS = {("robust_ac", 0): [0.0, 1.0], ("robust_ac", 1): [1.0, 1.0],
           ("ac", 0): [0.0, 0.0], ("ac", 1): [0.0, 1.0]}


def test_one_row_per_method_with_the_seeds_as_the_band(
        runs: dict[tuple[str, int], Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    eval_gym = load_script("eval_gym")
    by_dir = {str(path): RETURNS[key] for key, path in runs.items()}
    monkeypatch.setattr(eval_gym, "episode_returns",
                        lambda run, episodes, seed, deterministic=True: by_dir[str(run)])
    out = tmp_path / "scores.json"
    assert eval_gym.main([*map(str, runs.values()), "--episodes", "2", "--json", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    data = json.loads(out.read_text())
    assert len(data["runs"]) == 4 and data["median"] is None  # two methods: no joint median
    methods = {m["method"]: m for m in data["methods"]}
    assert set(methods) == {"robust_ac train_R=0.15", "ac train_R=0"}
    for algo, label in (("robust_ac", "robust_ac train_R=0.15"), ("ac", "ac train_R=0")):
        means = [sum(RETURNS[algo, s]) / 2 for s in (0, 1)]
        m = methods[label]
        assert m["env_id"] == "FrozenLake-v1" and m["algo"] == algo and m["n_seeds"] == 2
        assert m["seeds"] == [0, 1]
        assert m["median"] == statistics.median(means)
        assert (m["min"], m["max"]) == (min(means), max(means))
        assert m["runs"] == [str(runs[algo, 0]), str(runs[algo, 1])]
        rows = [line for line in printed if line.startswith(f"FrozenLake-v1 {label}:")]
        assert len(rows) == 1 and ("median over 2 seed(s) of the mean return "
                                   f"{eval_gym.number(m['median'])}") in rows[0]
    assert methods["robust_ac train_R=0.15"]["median"] == 0.75
    assert methods["ac train_R=0"]["median"] == 0.25
    # printed as they are (with .1f they read 0.8 and 0.2)
    assert ("FrozenLake-v1 robust_ac train_R=0.15: median over 2 seed(s) of the mean return "
            "0.75 (min 0.5, max 1)") in printed
    assert ("FrozenLake-v1 ac train_R=0: median over 2 seed(s) of the mean return 0.25 "
            "(min 0, max 0.5)") in printed
    assert any(line.startswith(f"{runs['ac', 1]}: ac train_R=0  mean 0.5  std 0.5  over 2 ")
               for line in printed), printed
    # one method: the joint median is back, and equals the method's
    assert eval_gym.main([str(runs["ac", 0]), str(runs["ac", 1]), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert len(data["methods"]) == 1 and data["median"] == data["methods"][0]["median"] == 0.25


@pytest.mark.parametrize(("value", "text"), [
    (0.851, "0.851"), (-263.1, "-263.1"), (9954.2, "9954.2"), (0.75, "0.75"), (1.0, "1"),
    (0.0, "0"), (-0.0123456, "-0.01235"), (123.456, "123.5"), (-12345.67, "-12345.7"),
    (float("nan"), "nan")])
def test_returns_print_with_enough_digits(value: float, text: str) -> None:
    """Four significant digits, one decimal from 1000 on: 0.851 is not 0.8, 9954.2 not
    9954."""
    assert load_script("eval_gym").number(value) == text


def test_the_command_line_still_plays_a_run(runs: dict[tuple[str, int], Path],
                                            tmp_path: Path) -> None:
    out = tmp_path / "scores.json"
    proc = subprocess.run([sys.executable, str(SCRIPTS / "eval_gym.py"), str(runs["ac", 1]),
                           "--episodes", "3", "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["runs"][0]["episodes"] == 3 and 0.0 <= data["runs"][0]["mean"] <= 1.0
    assert data["methods"][0]["n_seeds"] == 1 and data["median"] == data["runs"][0]["mean"]
    assert "FrozenLake-v1 ac train_R=0: median over 1 seed(s)" in proc.stdout
