"""The layout of ``src/robust_ac`` (docs/method.md, *The layout of the code*): model-free parts
never import the model (§5), envs, evaluators, the run directory and the uncertainty sets never
import a learner, nothing below the tools wing imports it, no two modules import each other
(directly or around a longer circle), no module imports another's ``_private`` name, one module
reads a run directory, no file is over 500 lines, and the code map names every module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "robust_ac"

# the model-free side: the actor-critic algorithms, RARL, the sampler, robust TD, the
# networks, action sampling and the worst-state memory
MODEL_FREE = ["algos/actor_critic.py", "algos/rarl.py", "sampler.py", "robust_td.py",
              "nets.py", "policies.py", "critics.py", "actions.py", "worst_states.py",
              "optim.py", "algos/base.py", "losses.py", "surrogates.py", "algos/ppo.py",
              "algos/sac.py", "collector.py", "targets.py", "replay.py"]
# what they must not import: the tabular model, its exact solvers and simulator
FORBIDDEN = ("robust_ac.mdp", "robust_ac.gradients", "robust_ac.evaluation",
             "robust_ac.envs.simulator", "robust_ac.envs.garnet", "robust_ac.envs.toy_text",
             "robust_ac.evaluation.diagnosis", "robust_ac.paper_eval")
# the learners: what an env or an evaluator must not import
LEARNERS = ("robust_ac.algos", "robust_ac.robust_td", "robust_ac.sampler", "robust_ac.replay",
            "robust_ac.collector", "robust_ac.gradients", "robust_ac.build", "robust_ac.trainer")
EVALUATORS = "robust_ac.evaluation"
TOOLS = "robust_ac.tools"  # the command-line wing: imports the library, never imported by it
# below the learners: what must stay importable without running one
NO_LEARNER = ("robust_ac.envs", EVALUATORS, "robust_ac.run_dir", "robust_ac.uncertainty")
MAX_LINES = 500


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


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _within(m, NO_LEARNER)))
def test_envs_and_evaluators_do_not_import_a_learner(module: str) -> None:
    """An env says what the env is, an evaluator scores a policy, the run directory is files
    and an uncertainty set is math: none runs a learner (not even through another module)."""
    found = sorted(n for n in reachable(module) if _within(n, LEARNERS))
    assert not found, f"{module} imports {found}"


def test_nothing_below_the_tools_imports_them() -> None:
    """``robust_ac.tools`` is the top: every module outside it stays importable without it."""
    found = {m: sorted(n for n in imported if _within(n, (TOOLS,)))
             for m, imported in GRAPH.items() if not _within(m, (TOOLS,))}
    found = {m: names for m, names in found.items() if names}
    assert not found, f"modules below the tools import them: {found}"


def test_the_boundary_checks_can_fail() -> None:
    assert _within("robust_ac.algos.rarl", LEARNERS) and not _within("robust_ac.actions",
                                                                      LEARNERS)
    assert "robust_ac.mdp" in reachable("robust_ac.envs.garnet")
    assert "robust_ac.sampler" in reachable("robust_ac.config")  # through a function
    assert _within("robust_ac.tools.perturb", (TOOLS,)) and not _within("robust_ac.toolsx",
                                                                         (TOOLS,))


# ------------------------------------------------------------------ private names, sizes, readers
def private_imports(path: Path) -> list[str]:
    """The ``_private`` names ``path`` takes from another project module: ``from m import _x``
    and ``m._x`` on a project module ``m`` it imported (dunder names aside)."""
    tree = ast.parse(path.read_text())
    modules: set[str] = set()  # local names bound to project modules
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("robust_ac"):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"from {node.module} import {alias.name}")
                elif f"{node.module}.{alias.name}" in MODULES:
                    modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("robust_ac") and alias.asname:
                    modules.add(alias.asname)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            found.append(f"{node.value.id}.{node.attr}")
    return found


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_private_name(module: str) -> None:
    found = private_imports(MODULES[module])
    assert not found, f"{module} uses private names of other modules: {found}"


def test_the_private_check_can_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from robust_ac.envs.classic import _x, PhysicalEnv\n"
                   "from robust_ac.evaluation import monte_carlo\n"
                   "import robust_ac.mdp as mdp\n"
                   "y = monte_carlo._helper + mdp._affine + monte_carlo.__name__\n")
    assert sorted(private_imports(bad)) == ["from robust_ac.envs.classic import _x",
                                            "mdp._affine", "monte_carlo._helper"]


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: str(p.relative_to(SRC)))
def test_no_file_is_over_500_lines(path: Path) -> None:
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(SRC)} has {n} lines (at most {MAX_LINES})"


RUN_FILE_NAMES = {"metrics.csv", "config.yaml", ".hydra"}
# robust_ac.paths looks for the *configs* directory's config.yaml, not a run's
RUN_FILE_READERS = {"robust_ac.run_dir", "robust_ac.paths"}


def run_file_names(path: Path) -> list[str]:
    """The string constants of ``path`` (docstrings aside) that name a run directory's
    config or metrics file, or Hydra's config folder, as a path component."""
    tree = ast.parse(path.read_text())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                                | ast.AsyncFunctionDef)
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    return [node.value for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings
            and any(part in RUN_FILE_NAMES for part in node.value.split("/"))]


@pytest.mark.parametrize("module", sorted(set(MODULES) - RUN_FILE_READERS))
def test_one_module_reads_a_run_directory(module: str) -> None:
    """Only ``robust_ac.run_dir`` names a run's ``config.yaml`` / ``metrics.csv`` (or
    ``.hydra``) as a path: every other module reads a run through it."""
    found = run_file_names(MODULES[module])
    assert not found, f"{module} names run files itself: {found} (use robust_ac.run_dir)"


def test_the_reader_check_can_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text('"""Reads config.yaml."""\nimport csv\np = d / "metrics.csv"\n'
                   'q = d / ".hydra/config.yaml"\nmsg = f"no config.yaml in {d}"\n')
    assert run_file_names(bad) == ["metrics.csv", ".hydra/config.yaml"]


def code_map() -> str:
    """The section *The layout of the code* of docs/method.md."""
    text = (SRC.parents[1] / "docs" / "method.md").read_text()
    start = text.index("## The layout of the code")
    end = text.index("\n## ", start + 1)
    return text[start:end]


@pytest.mark.parametrize("path", sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py"),
                         ids=lambda p: str(p.relative_to(SRC)))
def test_the_code_map_names_every_module(path: Path) -> None:
    assert path.name in code_map(), \
        f"docs/method.md's code map does not name {path.relative_to(SRC)}"


def test_the_wheel_lists_every_package() -> None:
    """A sub-package missing from pyproject.toml's ``packages`` is missing from the wheel
    (``pip install .`` then fails to import it): every package under src/robust_ac is listed."""
    import tomllib

    listed = set(tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())
                 ["tool"]["setuptools"]["packages"])
    packages = {module_name(p) for p in SRC.rglob("__init__.py")}
    assert packages <= listed, f"pyproject.toml does not list {sorted(packages - listed)}"
