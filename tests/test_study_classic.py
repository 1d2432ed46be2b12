"""scripts/study_classic.py --quick: both tables, finite returns, and a second call is cached
(a slow test: it trains); the jobs, labels and grids, which need no training, fast."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "study_classic.py"


def _call(out: Path) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    return proc, time.perf_counter() - t0


def _rows(table: str) -> list[str]:
    return [line for line in table.splitlines() if line.startswith("| ")][1:]


def test_the_jobs_labels_and_grids() -> None:
    study = load_script("study_classic")
    quick = study.study_jobs(None, True)
    assert [j.key for j in quick] == ["cartpole/robust_ac_R0.05_s0", "cartpole/ac_R0.05_s0"]
    assert all("iterations=2" in j.overrides(True) for j in quick)
    assert not any("iterations=2" in j.overrides(False) for j in quick)
    full = study.study_jobs(None, False)
    keys = [j.key for j in full]
    assert len(keys) == len(set(keys)) == 3 + 3 + 2 * 2 + 4
    assert "cartpole/ac_R0.1_g0.891_s0" in keys and "acrobot/robust_ac_R0.1_s1" in keys
    assert len(study.study_jobs(1, False)) == 1 + 1 + 2 + 4
    check = next(j for j in full if j.gamma is not None)
    assert f"env.gamma={check.gamma}" in check.overrides(False)
    assert study.group_label("ac", 0.1, 0.891) == "ac at γ = 0.891"
    assert study.group_label("robust_ac", 0.05, None) == "robust_ac R = 0.05"
    assert study.group_label("ac", 0.05, study.NOMINAL_GAMMA) == "ac"
    for param in study.PARAMS:
        assert study.grid_factors(param, 3) == [0.5, 1.0, 2.0]
        factors = study.grid_factors(param, None)
        assert min(factors) <= 0.5 and max(factors) >= 2.0 and 1.0 in factors
    with pytest.raises(SystemExit) as err:
        study.main(["--seeds", "0"])
    assert err.value.code == 2


@pytest.mark.slow
def test_quick_study_writes_both_tables_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "study"
    first, _ = _call(out)
    assert first.returncode == 0, first.stderr[-3000:]
    text = (out / "results.md").read_text()
    runs_part, _, perturb_part = text.partition("**Return under perturbed physics**")
    assert perturb_part, text
    runs_rows = [r for r in _rows(runs_part) if r.startswith("| CartPole-v1")]
    assert len(runs_rows) == 2, text
    assert any("| robust_ac |" in r for r in runs_rows) and any("| ac |" in r for r in runs_rows)
    perturb_rows = [r for r in _rows(perturb_part) if not r.startswith("| runs")]
    assert len(perturb_rows) == 2, text
    assert "n/a" not in perturb_part, text

    data = json.loads((out / "results.json").read_text())
    assert len(data["runs"]) == 2 and data["quick"] is True
    for rec in data["runs"]:
        for k in ("gym_mean", "gym_std", "worst_case_J", "nominal_return_mean",
                  "greedy_return_mean", "wall_s"):
            assert math.isfinite(rec[k]), (k, rec)
        assert rec["gym_episodes"] == 2 and not rec["cached"]
    for group in data["perturbation"]:
        for p in ("length", "masspole", "force_mag"):
            assert len(group[p]["median"]) == 3
            assert all(math.isfinite(x) for x in group[p]["median"])
            assert all(math.isfinite(v) for v in group[p]["at"].values())

    summaries = sorted(out.glob("runs/*/*/summary.json"))
    assert len(summaries) == 2
    stamps = [p.stat().st_mtime_ns for p in summaries]
    second, _ = _call(out)
    assert second.returncode == 0, second.stderr[-3000:]
    assert second.stdout.count("(cached") == 2, second.stdout
    assert [p.stat().st_mtime_ns for p in summaries] == stamps  # nothing trained again
    assert all(rec["cached"] for rec in json.loads((out / "results.json").read_text())["runs"])
