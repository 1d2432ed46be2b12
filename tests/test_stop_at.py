"""``stop_at=<metric>:<value>``: a run stops at the first evaluation where the metric is at
least the value, writes its checkpoint, policy and summary as a finished run does, and says
where it stopped; a malformed value or a metric the run's evaluator does not log is refused
before any training."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from robust_ac.build import validate
from robust_ac.checkpoint import CHECKPOINT
from robust_ac.config import STOP_METRICS, ConfigError, parse_stop_at
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

REPO = Path(__file__).resolve().parents[1]
TINY = ["algo=rpg", "progress=false", "log_every=5"]
MC = ["eval.method=mc", "eval.episodes=4", "eval.rollouts=2", "eval.starts=8",
      "eval.candidates=8", "eval.max_steps=50", "eval.every=5"]


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize(("text", "exact", "expected"), [
    ("robust/normalized_score:0.99", True, ("robust/normalized_score", 0.99)),
    ("normalized_score:1", True, ("robust/normalized_score", 1.0)),
    ("worst_case_J:-3.5", False, ("robust/worst_case_J", -3.5)),
    ("greedy_return_mean:475", False, ("eval/greedy_return_mean", 475.0)),
    ("eval/greedy_return_mean:475", None, ("eval/greedy_return_mean", 475.0)),
    ("normalized_score:0.9", None, ("robust/normalized_score", 0.9)),
])
def test_a_metric_by_its_full_or_short_name(text: str, exact: bool | None,
                                            expected: tuple[str, float]) -> None:
    assert parse_stop_at(text, exact) == expected


@pytest.mark.parametrize(("text", "exact", "piece"), [
    ("normalized_score", True, "<value> a number"),
    ("normalized_score:", True, "<value> a number"),
    (":0.5", True, "<value> a number"),
    ("normalized_score:abc", True, "<value> a number"),
    ("normalized_score:nan", True, "<value> a number"),
    ("normalized_score:0.9", False, "this run's evaluator does not log that one"),
    ("greedy_return_mean:400", True, "this run's evaluator does not log that one"),
    ("no_such_metric:1", None, "eval/greedy_return_mean"),
])
def test_a_bad_stop_at_names_what_is_allowed(text: str, exact: bool | None,
                                             piece: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_stop_at(text, exact)
    message = str(info.value)
    assert message.startswith(f"invalid config: stop_at={text!r}; allowed: <metric>:<value>")
    assert piece in message and "\n" not in message


def test_validate_knows_the_evaluator_of_the_env() -> None:
    validate(compose_cfg(*TINY, "stop_at=normalized_score:0.9"))  # garnet: exact
    validate(compose_cfg(*TINY, *MC, "stop_at=greedy_return_mean:0"))
    validate(compose_cfg("env=cartpole", "stop_at=eval/greedy_return_mean:475"))
    for overrides in (["stop_at=greedy_return_mean:0"],  # garnet, exact evaluation
                      ["env=cartpole", "stop_at=normalized_score:0.9"],  # Monte Carlo
                      ["eval.method=mc", "stop_at=robust/nominal_J:1"],
                      ["stop_at=0.5"]):
        with pytest.raises(ConfigError, match=r"^invalid config: stop_at="):
            validate(compose_cfg(*TINY, *overrides))


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("evaluation", ["exact", "mc"])
def test_a_run_stops_at_its_target_and_finishes(tmp_path: Path, evaluation: str) -> None:
    target = "normalized_score:-1e9" if evaluation == "exact" else "greedy_return_mean:-1e9"
    extra = MC if evaluation == "mc" else []
    cfg = compose_cfg(*TINY, *extra, "iterations=40", f"stop_at={target}")
    summary = train(cfg, tmp_path)
    stopped = summary["stopped_at_target"]
    assert stopped["iteration"] == 5 and stopped["budget"] == 40
    assert stopped["metric"] == ("robust/normalized_score" if evaluation == "exact"
                                 else "eval/greedy_return_mean")
    assert stopped["target"] == -1e9 and stopped["value"] >= -1e9
    assert summary["iterations"] == 5
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    state = torch.load(tmp_path / CHECKPOINT, weights_only=False)
    assert state["iteration"] == 5
    assert (tmp_path / "policy.pt").exists() and (tmp_path / "policy.npy").exists()
    rows = _rows(tmp_path)
    assert [int(r["iteration"]) for r in rows] == [0, 5]
    # every metric stop_at accepts for this evaluator is one it logs
    assert set(STOP_METRICS[evaluation == "exact"]) <= set(rows[0])


def test_a_target_not_reached_runs_the_whole_budget(tmp_path: Path) -> None:
    summary = train(compose_cfg(*TINY, "iterations=10", "stop_at=worst_case_J:1e9"), tmp_path)
    assert summary["iterations"] == 10 and "stopped_at_target" not in summary


def test_the_cli_says_where_it_stopped_and_refuses_a_bad_target(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    cmd = [sys.executable, str(REPO / "train.py"), *TINY, "iterations=40"]
    good = subprocess.Popen([*cmd, "stop_at=robust/normalized_score:-1e9",
                             f"hydra.run.dir={tmp_path / 'good'}"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bad = subprocess.Popen([*cmd, "stop_at=greedy_return_mean:475",
                            f"hydra.run.dir={tmp_path / 'bad'}"], cwd=tmp_path, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = good.communicate(timeout=300)
    assert good.returncode == 0, err
    block = out[out.index("run finished"):]
    assert "stopped at target" in block
    assert "robust/normalized_score = " in block and ">= -1e+09 at iteration 5 (of 40)" in block
    out, err = bad.communicate(timeout=300)
    assert bad.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "error: invalid config: stop_at='greedy_return_mean:475'; allowed: "), err
    assert not (tmp_path / "bad").exists()
