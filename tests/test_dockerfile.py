"""The Dockerfile's structure (it cannot be built here): a pinned base, dependencies cached
before the source, the README's install command, a non-root user, ``python train.py``."""

from __future__ import annotations

import json
import re
import shlex
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
INSTALL = 'pip install -e ".[dev]" -c constraints.txt'  # the README's install line


def instructions() -> list[tuple[str, str]]:
    """``(INSTRUCTION, arguments)`` of the Dockerfile, continuation lines joined."""
    out: list[tuple[str, str]] = []
    pending = ""
    for raw in (REPO / "Dockerfile").read_text().splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line, pending = pending + line, ""
        word, _, rest = line.partition(" ")
        out.append((word.upper(), rest.strip()))
    return out


def build_args() -> dict[str, str]:
    args: dict[str, str] = {}
    for word, rest in instructions():
        if word == "ARG" and "=" in rest:
            name, value = rest.split("=", 1)
            args[name] = value.strip('"')
    return args


def index_of(predicate: Callable[[str, str], bool]) -> int:
    for i, item in enumerate(instructions()):
        if predicate(*item):
            return i
    raise AssertionError("no instruction matches")


def copy_sources(word: str, rest: str) -> list[str]:
    """What a COPY instruction copies (its flags and destination left out)."""
    if word != "COPY":
        return []
    return [a for a in shlex.split(rest) if not a.startswith("--")][:-1]


def test_base_image_is_pinned_and_cpu_by_default() -> None:
    (base,) = [rest for word, rest in instructions() if word == "FROM"]
    image = build_args()["BASE_IMAGE"] if base in ("${BASE_IMAGE}", "$BASE_IMAGE") else base
    assert re.fullmatch(r"python:3\.\d+\.\d+-slim(-[a-z]+)?(@sha256:[0-9a-f]{64})?", image), (
        f"{image}: pin an exact python:X.Y.Z-slim tag")
    index = build_args()["TORCH_INDEX_URL"]
    assert index.startswith("https://download.pytorch.org/whl/") and index.endswith("/cpu")


def test_dependencies_are_installed_before_the_source_is_copied() -> None:
    deps = index_of(lambda w, r: {"pyproject.toml", "constraints.txt"} <= set(copy_sources(w, r)))
    install = index_of(lambda w, r: w == "RUN" and INSTALL in r)
    source = index_of(lambda w, r: bool({".", "src", "src/"} & set(copy_sources(w, r))))
    assert deps < install < source, instructions()
    # the dependency layer must not see the source, or every edit would reinstall everything
    assert set(copy_sources(*instructions()[deps])) == {"pyproject.toml", "constraints.txt"}


def test_install_command_matches_the_readme() -> None:
    (run,) = [rest for word, rest in instructions() if word == "RUN" and "pip install" in rest]
    assert INSTALL in run
    assert "${TORCH_INDEX_URL}" in run  # the CPU (or chosen CUDA) torch build
    readme = REPO / "README.md"
    if not readme.exists():
        pytest.skip("README.md is not written yet")
    lines = [line.strip() for line in readme.read_text().splitlines()]
    assert INSTALL in lines, f"README.md must contain the line: {INSTALL}"


def test_ci_uses_the_same_install_command() -> None:
    ci = REPO / ".ci" / "run"
    if not ci.exists():
        pytest.skip("no .ci/run")
    assert INSTALL in ci.read_text()


def test_runs_as_a_non_root_user() -> None:
    users = [rest for word, rest in instructions() if word == "USER"]
    assert users and users[-1].split(":")[0] not in ("root", "0")
    assert index_of(lambda w, r: w == "USER") < index_of(lambda w, r: w == "CMD")


def test_default_command_is_train_py() -> None:
    (cmd,) = [rest for word, rest in instructions() if word == "CMD"]
    assert json.loads(cmd) == ["python", "train.py"]


def test_dockerignore_keeps_local_state_out() -> None:
    ignored = {line.strip().rstrip("/") for line in
               (REPO / ".dockerignore").read_text().splitlines()
               if line.strip() and not line.startswith("#")}
    assert {".git", ".venv", "outputs", "multirun"} <= ignored
    for needed in ("pyproject.toml", "constraints.txt", "src", "configs", "train.py",
                   "README.md"):
        assert needed not in ignored
