#!/usr/bin/env python
"""Compare two sets of training runs bit for bit (a refactoring must not change a run).

    python scripts/check_bit_identity.py BEFORE_ROOT AFTER_ROOT [--expect COLUMN ...]

Each root holds run directories of the same names (``python train.py ...
hydra.run.dir=<root>/<name>``, once from the old checkout, once from the new). For every
name: ``policy.pt`` (every tensor ``torch.equal``), ``policy.npy`` (``np.array_equal``) and
``metrics.csv`` (every column but the timing ones, compared as the written text) must be
identical. ``--expect`` names metrics a change is meant to alter: they are reported (how
many rows differ) but do not fail the check. Exit status 1 on any other difference.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robust_ac.run_dir import METRICS

TIMING = {"charts/SPS", "charts/iterations_per_s"}


def _tensors_equal(a: Any, b: Any, where: str, out: list[str]) -> None:
    """Walk nested dicts/lists of tensors; record every place where ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            out.append(f"{where}: keys {sorted(a.keys() ^ b.keys())} differ")
        for k in a.keys() & b.keys():
            _tensors_equal(a[k], b[k], f"{where}.{k}", out)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _tensors_equal(x, y, f"{where}[{i}]", out)
    elif isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        if a.dtype != b.dtype or a.shape != b.shape or not torch.equal(a, b):
            out.append(f"{where}: tensors differ")
    elif a != b:
        out.append(f"{where}: {a!r} != {b!r}")


def _metrics(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open() as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def compare(before: Path, after: Path, expected: set[str]) -> tuple[list[str], list[str]]:
    """``(failures, notes)`` for one run directory pair."""
    bad: list[str] = []
    notes: list[str] = []
    for name in ("policy.pt",):
        if (before / name).exists() or (after / name).exists():
            a = torch.load(before / name, map_location="cpu", weights_only=False)
            b = torch.load(after / name, map_location="cpu", weights_only=False)
            _tensors_equal(a, b, name, bad)
    if (before / "policy.npy").exists() or (after / "policy.npy").exists():
        if not np.array_equal(np.load(before / "policy.npy"), np.load(after / "policy.npy")):
            bad.append("policy.npy differs")
    cols_a, rows_a = _metrics(before / METRICS)  # as written: the text is compared
    cols_b, rows_b = _metrics(after / METRICS)
    if len(rows_a) != len(rows_b):
        bad.append(f"metrics.csv: {len(rows_a)} rows before, {len(rows_b)} after")
    for col in sorted(set(cols_a) ^ set(cols_b)):
        (notes if col in expected else bad).append(
            f"metrics.csv: column {col} only {'before' if col in cols_a else 'after'}")
    for col in [c for c in cols_a if c in cols_b and c not in TIMING]:
        diff = sum(ra[col] != rb[col] for ra, rb in zip(rows_a, rows_b, strict=False))
        if diff:
            (notes if col in expected else bad).append(
                f"metrics.csv: {col} differs in {diff}/{len(rows_a)} rows")
    return bad, notes


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--expect", nargs="*", default=[], help="metrics meant to change")
    args = ap.parse_args()
    names = sorted(p.name for p in args.before.iterdir() if (p / METRICS).exists())
    failed = 0
    for name in names:
        if not (args.after / name / METRICS).exists():
            print(f"{name}: MISSING after")
            failed += 1
            continue
        bad, notes = compare(args.before / name, args.after / name, set(args.expect))
        status = "identical" if not bad else "DIFFERENT"
        what = [p for p in ("policy.pt", "policy.npy") if (args.before / name / p).exists()]
        print(f"{name}: {status} ({', '.join(what)}, metrics.csv without timing columns)")
        for line in bad:
            print(f"  FAIL {line}")
        for line in notes:
            print(f"  expected change: {line}")
        failed += bool(bad)
    print(f"{len(names) - failed}/{len(names)} runs bit-identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
