"""``robust_ac.study``: the tables, medians and ranges over seeds, the grid factors, the cache
of a run's scores, a finished run read back instead of trained, the pool of jobs and a run's
env steps, each against an answer worked out by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from robust_ac import study
from robust_ac.study import sb3


def test_a_markdown_table_and_its_rule() -> None:
    assert study.markdown_table(["a", "b"], [["1", "2"], ["3", "4"]]).splitlines() == [
        "| a | b |", "|-|-|", "| 1 | 2 |", "| 3 | 4 |"]
    assert study.markdown_table(["x"], [], rule="---|") == "| x |\n|---|"


def test_numbers_or_n_a() -> None:
    assert study.fmt(1.2345, ".2f") == "1.23" and study.fmt(7, ".0f") == "7"
    assert study.fmt(None, ".1f") == study.fmt(math.nan, ".1f") == "n/a"
    assert study.fmt(math.inf, ".1f") == "n/a"


def test_medians_and_ranges_over_seeds() -> None:
    assert study.median([3, 1, 2]) == 2.0 and isinstance(study.median([3, 1, 2]), float)
    assert study.median([1.0, 4.0]) == 2.5
    assert math.isnan(study.median_or_nan([])) and study.median_or_nan([5.0, 1.0, 2.0]) == 2.0
    assert study.median_range([4.0, -1.0, 2.0, 10.0]) == (3.0, -1.0, 10.0)


def test_groups_keep_the_first_seen_order() -> None:
    rows = [("b", 1), ("a", 2), ("b", 3)]
    assert study.group_by(rows, lambda r: r[0]) == {"b": [("b", 1), ("b", 3)], "a": [("a", 2)]}
    assert list(study.group_by(rows, lambda r: r[0])) == ["b", "a"]


def test_the_value_at_a_grid_factor() -> None:
    factors, values = [0.5, 1.0, 2.0], [10.0, 20.0, 30.0]
    assert study.value_at(factors, values, 1.0) == 20.0
    assert study.value_at(factors, values, 1.0 + 1e-12) == 20.0
    assert study.value_at(factors, values, 1.5) is None  # not a point of the grid


def test_grid_factors_of_a_scaled_grid_and_a_quick_run() -> None:
    full = study.grid_factors("cartpole_length")
    assert min(full) <= 0.5 and max(full) >= 2.0 and 1.0 in full
    assert study.grid_factors("cartpole_length", 3, (0.5, 1.0, 2.0)) == [0.5, 1.0, 2.0]
    assert study.grid_factors("cartpole_length", 2, (0.5, 1.0, 2.0)) == [0.5, 1.0]
    assert study.grid_factors("cartpole_length", 3) == [0.5, 1.25, 2.0]  # evenly spaced


def test_a_cached_result_is_read_only_for_its_spec(tmp_path: Path) -> None:
    path = tmp_path / "study_gym.json"
    assert study.cached(path, {"episodes": 2}) is None  # no file
    path.write_text(json.dumps({"spec": {"episodes": 2}, "mean": 1.5}))
    assert study.cached(path, {"episodes": 2}) == {"spec": {"episodes": 2}, "mean": 1.5}
    assert study.cached(path, {"episodes": 3}) is None  # made otherwise: computed again


def test_a_finished_run_is_read_back_not_trained(tmp_path: Path) -> None:
    (tmp_path / "summary.json").write_text(json.dumps({"wall_s": 3.0}))
    assert study.train_run(tmp_path, ["algo=nope"]) == ({"wall_s": 3.0}, True)


def test_a_study_runs_overrides() -> None:
    assert study.train_overrides("cartpole", "ac", 0.1, 2) == [
        "env=cartpole", "algo=ac", "R=0.1", "seed=2", "progress=false", "threads=1"]
    quick = study.train_overrides("cartpole", "ac", 0.1, 2, gamma=0.9, extra=("x=1",),
                                  quick=True)
    assert quick[:6] == ["env=cartpole", "algo=ac", "R=0.1", "seed=2", "env.gamma=0.9", "x=1"]
    assert quick[6:8] == ["progress=false", "threads=1"]
    assert tuple(quick[8:]) == study.QUICK_TRAIN


def _square(x: int, offset: int) -> int:
    return x * x + offset


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_jobs_come_back_in_their_order(n_jobs: int) -> None:
    seen: list[tuple[int, int]] = []
    got = study.run_jobs(_square, [3, 1, 2], 10, n_jobs=n_jobs,
                         done=lambda job, r: seen.append((job, r)))
    assert got == [19, 11, 14]
    assert sorted(seen) == [(1, 11), (2, 14), (3, 19)]


def test_env_steps_is_the_mean_logged_times_the_iterations(tmp_path: Path) -> None:
    (tmp_path / "metrics.csv").write_text(
        "iteration,charts/env_steps,robust/worst_case_J\n0,100,\n10,300,\n20,,5.0\n")
    assert study.env_steps(tmp_path, 30) == 6000  # (100 + 300) / 2 * 30
    assert study.env_steps(tmp_path / "missing", 30) is None


def test_the_sb3_module_imports_without_stable_baselines3() -> None:
    assert isinstance(sb3.has_sb3(), bool)
