"""Import boundaries: model-free parts never import the model (docs/method.md §5), envs and
evaluators never import a learner, nothing imports the command line, and no two modules of
``src/robust_ac`` import each other (directly or around a longer circle)."""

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
             "robust_ac.diagnose", "robust_ac.paper_eval")
# the learners: what an env or an evaluator must not import
LEARNERS = ("robust_ac.algos", "robust_ac.robust_td", "robust_ac.sampler", "robust_ac.replay",
            "robust_ac.collector", "robust_ac.gradients", "robust_ac.build", "robust_ac.trainer")
EVALUATORS = "robust_ac.evaluation"
CLI = "robust_ac.cli"
# still reads CONFIG_DIR from robust_ac.cli; robust_ac.paths has it now (drop the entry once
# the module imports it from there)
CLI_IMPORTERS_LEFT = frozenset({"robust_ac.perturb"})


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


# ------------------------------------------------------------------ the module import graph
def module_name(path: Path) -> str:
    """``src/robust_ac/envs/npz.py`` -> ``robust_ac.envs.npz`` (a package: its ``__init__``)."""
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The longest prefix of ``name`` that is a module of ``src/robust_ac`` (``None``: none)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def project_imports(module: str) -> set[str]:
    """The project modules ``module`` imports anywhere in its file (at the top, inside
    functions, ``if`` and ``try`` blocks; relative imports resolved): ``from a.b import c``
    counts as ``a.b.c`` where that is a module, else ``a.b``. Importing ``robust_ac.x.y``
    also runs the package ``robust_ac.x`` (its ``__init__``), counted too unless ``module``
    lies in that package (then it is already being imported); the root package is not
    counted (every import runs it first)."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package
                for _ in range(node.level - 1):
                    anchor = anchor.rpartition(".")[0]
                base = f"{anchor}.{base}" if base else anchor
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            target = _resolve(name)
            if target is None:
                continue
            found.add(target)
            parent = target.rpartition(".")[0]
            while "." in parent:  # the sub-packages the import runs on its way
                if not (module == parent or module.startswith(parent + ".")):
                    found.add(parent)
                parent = parent.rpartition(".")[0]
    found.discard(module)
    return found


GRAPH = {m: project_imports(m) for m in MODULES}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def reachable(module: str) -> set[str]:
    """Every project module importing ``module`` runs, at once or later (function-local
    imports included)."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        for nxt in GRAPH[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return seen


def _within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_no_import_cycles() -> None:
    cycles = import_cycles(GRAPH)
    circles = {" <-> ".join(c): {m: sorted(GRAPH[m] & set(c)) for m in c} for c in cycles}
    assert not cycles, f"import cycles among src/robust_ac modules: {circles}"


def test_the_cycle_check_can_fail() -> None:
    """Two modules importing each other, one of them from inside a function, are found; so
    is a longer circle; a one-way chain is not."""
    graph = {"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"e"}, "e": {"c"}, "f": {"a"}}
    assert import_cycles(graph) == [["a", "b"], ["c", "d", "e"]]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert "robust_ac.sampler" in GRAPH["robust_ac.config"]  # a function-local import
    assert "robust_ac.envs" in GRAPH["robust_ac.worst_states"]  # the package an import runs
    assert "robust_ac.envs" not in GRAPH["robust_ac.envs.npz"]  # its own: already running


@pytest.mark.parametrize("module", sorted(m for m in MODULES
                                          if _within(m, ("robust_ac.envs", EVALUATORS))))
def test_envs_and_evaluators_do_not_import_a_learner(module: str) -> None:
    """An env says what the env is and an evaluator scores a policy: neither runs a learner
    (not even through another module)."""
    found = sorted(n for n in reachable(module) if _within(n, LEARNERS))
    assert not found, f"{module} imports {found}"


def test_nothing_imports_the_command_line() -> None:
    """``robust_ac.cli`` is the top: every other module (``robust_ac.paths`` has the configs
    directory) stays importable without it."""
    found = sorted(m for m, imported in GRAPH.items() if CLI in imported)
    assert set(found) <= CLI_IMPORTERS_LEFT, f"{found} import {CLI}"


def test_the_boundary_checks_can_fail() -> None:
    assert _within("robust_ac.algos.rarl", LEARNERS) and not _within("robust_ac.actions",
                                                                      LEARNERS)
    assert "robust_ac.mdp" in reachable("robust_ac.envs.garnet")
    assert "robust_ac.sampler" in reachable("robust_ac.config")  # through a function
