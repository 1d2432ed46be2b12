"""``scripts/study_tabular.py --quick`` end to end (a slow test: it trains 12 runs), and its
pieces that need no training (fast)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch
from conftest import load_script

from robust_ac.evaluation.diagnosis import diagnose
from robust_ac.mdp import robust_value_iteration

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "study_tabular.py"


def _script() -> ModuleType:
    return load_script("study_tabular")


@pytest.mark.slow
def test_quick_study_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "study"
    cmd = [sys.executable, str(SCRIPT), "--quick", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = (out / "results.md").read_text()
    assert "Mode: **quick" in text and "### Targets" in text and "### Where robustness" in text
    for label in ("FrozenLake 4x4", "G(12,6), random r, terminal_prob 0.2",
                  "T-Garnet G(10,3)", "Machine replacement"):
        assert f"| {label}" in text, label
    data = json.loads((out / "results.json").read_text())
    assert {row["env"] for row in data["targets"]} == {"FrozenLake 4x4",
                                                       "G(12,6), random r, terminal_prob 0.2"}
    # rpg's default reaches J* even in the smoke run's 30 iterations
    assert all(max(row["rpg_gaps"]) <= 1e-3 for row in data["targets"])
    machine = next(row for row in data["suite"] if row["family"].startswith("Machine"))
    assert machine["rpg"] == [pytest.approx(machine["J_star_R"])]
    assert machine["pg"] == [pytest.approx(machine["J_nominal_at_R"])]
    summaries = sorted(out.glob("runs/**/summary.json"))
    assert len(summaries) == 12
    stamps = [p.stat().st_mtime_ns for p in summaries]
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert [p.stat().st_mtime_ns for p in summaries] == stamps  # finished runs are reused
    assert (out / "results.md").read_text().split("\n", 1)[1] == text.split("\n", 1)[1]


def test_update_docs_replaces_only_its_block(tmp_path: Path) -> None:
    study = _script()
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\n<!-- BEGIN GENERATED (scripts/reproduce.py) -->\nfigs\n"
                   "<!-- END GENERATED -->\n\n## Notes\n\nkept\n")
    study.update_docs("first", doc)
    study.update_docs("second", doc)
    text = doc.read_text()
    assert text.count(study.BEGIN) == 1 and "first" not in text
    assert text.startswith("# Results\n\n<!-- BEGIN GENERATED (scripts/reproduce.py) -->\nfigs")
    assert "## Notes\n\nkept\n" in text and text.endswith(f"{study.BEGIN}\nsecond\n{study.END}\n")
    doc.write_text(text + "\n### After\n\nalso kept\n")  # prose after the block
    study.update_docs("third", doc)
    expected = f"{study.BEGIN}\nthird\n{study.END}\n\n### After\n\nalso kept\n"
    assert doc.read_text().endswith(expected)


def test_machine_replacement_robust_policy_scraps_early() -> None:
    """The suite's example does what its docstring says: the nominal optimum repairs, the
    robust one scraps (earlier as R grows) because nature can send the machine to the wreck."""
    mdp = _script().machine_replacement()
    W = mdp.n_states - 1
    assert not mdp.P[:W, :, W].any()  # the wreck is unreachable under the nominal kernel
    assert mdp.P[:W, 2].sum() == 0  # scrapping terminates
    nominal = robust_value_iteration(mdp, 0.0)[1].argmax(-1)[:W]
    assert 2 not in nominal.tolist() and 1 in nominal.tolist()
    robust = robust_value_iteration(mdp, 0.2)[1].argmax(-1)[:W]
    assert robust.tolist() == [2] * W
    assert diagnose(mdp, 0.2).relative_price > 1.0


def test_signed_garnet_keeps_the_garnet_kernel() -> None:
    from robust_ac.envs import garnet

    g = garnet(10, 3, reward="random", seed=4, terminal_prob=0.3)
    s = _script().signed_garnet(4)
    assert torch.equal(s.P, g.P) and torch.allclose(s.r, 2 * g.r - 1)
    assert s.can_terminate and float(s.r.min()) < 0 < float(s.r.max())
    assert np.isclose(float(s.rho.sum()), 1.0)


def test_envs_selects_labels_that_hold_commas() -> None:
    """``--envs``: a label holding commas selects that row alone, whole or in a ';' list; a
    ',' list of substrings still works; an exact label does not also select the rows that
    contain it (the terminating G(30,20) row contains the plain one's label)."""
    study = _script()

    def labels(spec: str) -> list[str]:
        return [e.label for e in study.select_envs(spec, study.TARGET_ENVS)]

    plain = "G(30,20), random r"
    assert labels(plain) == [plain]
    assert labels(f"{plain};Taxi") == ["Taxi", plain]
    assert labels("CliffWalking,Taxi") == ["CliffWalking", "Taxi"]
    assert len(labels("G(30")) == 2  # a substring: both G(30,20) rows
    assert labels("Nope") == []


def test_env_filter_and_budget_options_are_checked(tmp_path: Path) -> None:
    """``--envs`` that matches nothing, ``--docs`` with a partial or overridden study and an
    override without ``=`` exit 2; a filtered, re-budgeted study builds only those jobs, with
    ``iterations=N``; ``--ac-override`` reaches the robust_ac runs only."""
    study = _script()
    for argv in (["--envs", "Nope", "--part", "targets"],
                 ["--envs", "Taxi", "--docs"], ["--ac-iterations", "7", "--docs"],
                 ["--ac-override", "algo.lr_schedule=linear", "--docs"],
                 ["--ac-override", "algo.lr_schedule"]):
        with pytest.raises(SystemExit) as err:
            study.main([*argv, "--out", str(tmp_path)])
        assert err.value.code == 2
    budget = study.replace(study.FULL, iterations={"robust_ac": 7, "ac": 7})
    envs = [e for e in study.TARGET_ENVS if "Taxi" in e.label]
    jobs = study.target_jobs(envs, budget)
    assert {j.key.split("/")[1] for j in jobs} == {"Taxi"}
    ac = [j for j in jobs if "robust_ac" in j.key]
    assert ac and all("iterations=7" in j.overrides for j in ac)
    assert not any("iterations=7" in j.overrides for j in jobs if "rpg" in j.key)
    probe = study.replace(budget, ac_overrides=("algo.lr_schedule=linear",))
    jobs = study.target_jobs(envs, probe)
    assert all("algo.lr_schedule=linear" in j.overrides for j in jobs if "robust_ac" in j.key)
    assert not any("algo.lr_schedule=linear" in j.overrides for j in jobs if "rpg" in j.key)
