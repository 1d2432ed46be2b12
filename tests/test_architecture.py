"""The learner/model separation (DESIGN.md §6): model-free parts never import the model."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "robust_ac"

# the model-free side: the actor-critic algorithms, RARL, the sampler, robust TD, the
# networks, action sampling and the worst-state memory
MODEL_FREE = ["algos/actor_critic.py", "algos/rarl.py", "sampler.py", "robust_td.py",
              "nets.py", "policies.py", "critics.py", "actions.py", "worst_states.py",
              "optim.py", "algos/base.py"]
# what they must not import: the tabular model, its exact solvers and simulator
FORBIDDEN = ("robust_ac.mdp", "robust_ac.gradients", "robust_ac.evaluation",
             "robust_ac.envs.simulator", "robust_ac.envs.garnet", "robust_ac.envs.toy_text",
             "robust_ac.envs.tabular_env", "robust_ac.diagnose", "robust_ac.paper_eval")


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names)."""
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


@pytest.mark.parametrize("module", MODEL_FREE)
def test_model_free_parts_do_not_import_the_model(module: str) -> None:
    found = sorted(n for n in imports(SRC / module)
                   if any(n == f or n.startswith(f + ".") for f in FORBIDDEN))
    assert not found, f"{module} imports {found}"


def test_the_check_can_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from robust_ac.mdp import robust_q\nimport robust_ac.gradients as g\n")
    assert {"robust_ac.mdp", "robust_ac.gradients"} <= imports(bad)


def test_exact_methods_receive_the_model_explicitly() -> None:
    from robust_ac.algos import ALGORITHMS

    needs = {name: spec.needs for name, spec in ALGORITHMS.items()}
    assert {n for n, v in needs.items() if v == "model"} == {"rpg", "srpg", "pg"}
    assert needs["robust_ac"] == needs["ac"] == "env"
