"""What a user reads: durations as a person writes them, the two times a run reports, and
messages that say what to do."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from robust_ac.cli import CONFIG_DIR, duration, summary_block
from robust_ac.trainer import train


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize(("seconds", "text"), [
    (0.0177, "0.018 s"), (8.3, "8.3 s"), (45.23, "45.2 s"), (59.96, "1 min 00 s"),
    (61.4, "1 min 01 s"), (1165.0, "19 min 25 s"), (3599.4, "59 min 59 s"),
    (3599.6, "1 h 00 min"), (3720.0, "1 h 02 min"), (7322.0, "2 h 02 min"),
])
def test_durations_read_as_a_person_writes_them(seconds: float, text: str) -> None:
    assert duration(seconds) == text


def test_the_end_block_gives_both_times(tmp_path: Path) -> None:
    block = summary_block("run finished", tmp_path, {"iterations": 3, "elapsed_s": 1170.2,
                                                     "wall_s": 1165.0})
    assert "  elapsed        19 min 30 s" in block
    assert "  training loop  19 min 25 s" in block
    assert "e+03" not in block


def test_a_run_reports_the_loop_and_the_whole_run(tmp_path: Path) -> None:
    summary = train(compose_cfg("algo=rpg", "progress=false", "iterations=5"), tmp_path)
    assert 0 < summary["wall_s"] < summary["elapsed_s"]
