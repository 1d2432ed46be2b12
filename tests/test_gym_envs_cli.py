"""Any gymnasium env through the real train.py: the slow path trains, a non-restorable env
and model-based algorithms on a model-free env are one line, exit 2, no run dir."""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY = ["iterations=2", "log_every=2", "algo.critic_steps=2", "algo.td_batch=4",
        "algo.pairs=4", "eval.episodes=2", "eval.rollouts=2", "eval.starts=2",
        "eval.candidates=2", "eval.max_steps=20", "progress=false"]
CASES = {
    "slow_path": ["env=gym", "env.name=gymnasium.envs.classic_control:CartPole-v1",
                  "algo=robust_ac", *TINY],
    "not_restorable": ["env=gym", "env.name=Blackjack-v1", "algo=robust_ac", *TINY],
    "rpg_on_cartpole": ["env=cartpole", "algo=rpg", "progress=false"],
    "rarl_on_cartpole": ["env=cartpole", "algo=rarl", *TINY],
    "srac_on_acrobot": ["env=acrobot", "algo=srac", *TINY],
}


Result = tuple[Path, subprocess.CompletedProcess[str]]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    base = tmp_path_factory.mktemp("gym_cli")

    def run(name: str) -> Result:
        run_dir = base / name
        proc = subprocess.run([sys.executable, str(REPO / "train.py"), *CASES[name],
                               f"hydra.run.dir={run_dir}"], cwd=base, capture_output=True,
                              text=True, timeout=600, check=False)
        return run_dir, proc

    with ThreadPoolExecutor(max_workers=len(CASES)) as pool:
        return dict(zip(CASES, pool.map(run, CASES), strict=True))


def test_any_gymnasium_id_trains_through_the_slow_path(runs) -> None:
    run_dir, proc = runs["slow_path"]
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == "gymnasium.envs.classic_control:CartPole-v1"
    assert {"worst_case_J", "worst_case_J_ci", "nominal_return_mean"} <= set(summary)
    assert (run_dir / "policy.pt").exists()


@pytest.mark.parametrize(("name", "piece"), [
    ("not_restorable", "cannot be restored to a given state"),
    ("rpg_on_cartpole", "needs the tabular model"),
    ("rarl_on_cartpole", "needs a tabular env"),
    ("srac_on_acrobot", "needs a tabular env"),
])
def test_refusals_are_one_line(runs, name: str, piece: str) -> None:
    run_dir, proc = runs[name]
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and piece in lines[0] and "Traceback" not in proc.stderr, lines
    assert not run_dir.exists()
