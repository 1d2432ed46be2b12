"""The repository's text stands alone: no file cites a document outside it or an issue
number, every ``docs/method.md §N`` it cites exists, and every relative link of the
markdown files resolves (the file, and the heading where the link names one)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Built from pieces so that this file does not match its own patterns.
OUTSIDE_RE = re.compile(r"\bDESIGN\.md\b|\.\./shared\b|/work" r"/shared\b", re.IGNORECASE)
ISSUE_RE = re.compile(
    r"\b(?:issues?|tickets?|PRs?|pull requests?)[\s\-]*(?:no\.?\s*)?#?\d+\b"  # "issue N", "PR #N"
    r"|\b(?:fix(?:es|ed)?|close[sd]?|resolve[sd]?|see|cf\.)\s+#\d+\b"       # "fixes" / "see" + #N
    r"|\(#\d+\)"                                                             # #N in brackets
    r"|\bgh-\d+\b",                                                          # gh-N
    re.IGNORECASE)
METHOD_CITE_RE = re.compile(r"method\.md`?\)?,?\s*§\s*(\d+)(?:\s*-\s*(\d+))?")
LINK_RE = re.compile(r"!?\[[^\]]*\]\(\s*([^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")
FENCE_RE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
CODE_SPAN_RE = re.compile(r"`[^`\n]*`")


def tracked_text_files() -> list[Path]:
    """Every file git tracks (the working tree's copy) that is text: no NUL byte in it."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                             capture_output=True).stdout.decode()
        names = [n for n in out.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):  # not a checkout: the project's folders
        names = [str(p.relative_to(ROOT)) for d in ("src", "tests", "scripts", "docs", "configs")
                 for p in (ROOT / d).rglob("*") if p.is_file()] + ["README.md"]
    files = []
    for name in names:
        path = ROOT / name
        if path.is_file() and b"\0" not in path.read_bytes()[:65536]:
            files.append(path)
    return files


def offences(text: str) -> list[str]:
    """The citations of an outside document or of an issue number in ``text``."""
    return [m.group(0) for m in OUTSIDE_RE.finditer(text)] + \
           [m.group(0) for m in ISSUE_RE.finditer(text)]


@pytest.mark.parametrize("text", [
    "see DESIGN" ".md §2", "as in .." "/shared/notes", "/work" "/shared/DESIGN", "iss" "ue 28",
    "Iss" "ue #28", "iss" "ues 10/11/12", "iss" "ue 10's target", "(" "#28)", "fixes" " #3",
    "se" "e #12", "P" "R #7", "g" "h-45", "iss" "ue-9", "iss" "ue no. 4"])
def test_the_patterns_catch_citations(text: str) -> None:
    assert offences(text), text


@pytest.mark.parametrize("text", [
    "G(30,20) #0 and G(30,20) #1", "seed #1 of 5", "colour #1f77b4", "## 2. Exact evaluation",
    "x = 3  # 3 values", "the issue quotes 14 s", "an issue: 3 runs", "tissue 3",
    "## 6. Robust PPO", "docs/method.md §5", "Fig. 4", "(#1f77b4)", "issued 3 warnings"])
def test_the_patterns_leave_legitimate_text_alone(text: str) -> None:
    assert not offences(text), text


def test_no_file_cites_an_outside_document_or_an_issue_number() -> None:
    found = [f"{p.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}"
             for p in tracked_text_files()
             for text in [p.read_text(errors="replace")]
             for regex in (OUTSIDE_RE, ISSUE_RE) for m in regex.finditer(text)]
    assert not found, "\n".join(found)


def method_sections() -> set[int]:
    text = (ROOT / "docs" / "method.md").read_text()
    return {int(n) for n in re.findall(r"^## (\d+)\.", text, re.MULTILINE)}


def test_every_cited_section_of_the_method_exists() -> None:
    sections = method_sections()
    assert {1, 2, 3, 4, 5} <= sections
    bad = []
    for path in tracked_text_files():
        for m in METHOD_CITE_RE.finditer(path.read_text(errors="replace")):
            cited = range(int(m.group(1)), int(m.group(2) or m.group(1)) + 1)
            bad += [f"{path.relative_to(ROOT)}: {m.group(0)!r}" for n in cited
                    if n not in sections]
    assert not bad, "\n".join(bad)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of ``path``'s headings (a repeated heading gets ``-1``, ``-2``, ...)."""
    seen: dict[str, int] = {}
    out = set()
    text = FENCE_RE.sub("", path.read_text())
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.MULTILINE):
        base = slug(heading)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def broken_links(path: Path) -> list[str]:
    """The relative links of the markdown file ``path`` whose file or heading is missing."""
    text = CODE_SPAN_RE.sub("", FENCE_RE.sub("", path.read_text()))
    bad = []
    for target in LINK_RE.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):  # http:, mailto:, ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            bad.append(f"{target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target} (no such heading)")
    return bad


def test_every_relative_link_of_the_docs_resolves() -> None:
    docs = [p for p in tracked_text_files() if p.suffix == ".md"]
    assert ROOT / "README.md" in docs and ROOT / "docs" / "results.md" in docs
    bad = [f"{p.relative_to(ROOT)}: {b}" for p in docs for b in broken_links(p)]
    assert not bad, "\n".join(bad)


def test_the_link_check_can_fail(tmp_path: Path) -> None:
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a.png").write_bytes(b"png")
    (tmp_path / "other.md").write_text("# Other\n\n## Deep RL: robust PPO and PPO\n")
    doc = tmp_path / "doc.md"
    doc.write_text("![a](figures/a.png) ![b](figures/b.png) [o](other.md) [x](missing.md)\n"
                   "[s](other.md#deep-rl-robust-ppo-and-ppo) [t](other.md#nothing-here)\n"
                   "[w](https://example.org/x) `[c](in/code.md)` [h](#local)\n\n## Local\n")
    assert broken_links(doc) == ["figures/b.png (no such file)", "missing.md (no such file)",
                                 "other.md#nothing-here (no such heading)"]
