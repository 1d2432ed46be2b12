"""Markdown tables and the statistics over seeds the studies print: a table, a number or
``n/a``, medians, a median with its range, grouping in first-seen order, the value at a
grid factor."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")
K = TypeVar("K", bound=Hashable)


def markdown_table(head: Sequence[str], rows: Iterable[Sequence[str]], rule: str = "-|") -> str:
    """A markdown table: the header, the rule (``rule`` once per column after a ``|``), the
    rows."""
    lines = ["| " + " | ".join(head) + " |", "|" + rule * len(head)]
    return "\n".join([*lines, *("| " + " | ".join(r) + " |" for r in rows)])


def fmt(x: Any, spec: str) -> str:
    """``x`` formatted with ``spec``; ``n/a`` for None or a value that is not finite."""
    return "n/a" if x is None or not math.isfinite(float(x)) else format(float(x), spec)


def median(xs: Iterable[float]) -> float:
    """The median, as a float."""
    return float(statistics.median(xs))


def median_or_nan(xs: Sequence[float]) -> Any:
    """``statistics.median`` of ``xs``; nan where it is empty."""
    return statistics.median(xs) if xs else math.nan


def median_range(xs: Sequence[float]) -> tuple[Any, float, float]:
    """``(median, min, max)`` of ``xs`` (``statistics.median``: the seeds' band)."""
    return statistics.median(xs), min(xs), max(xs)


def group_by(items: Iterable[T], key: Callable[[T], K]) -> dict[K, list[T]]:
    """``items`` by ``key``, the groups and their members in first-seen order."""
    out: dict[K, list[T]] = {}
    for item in items:
        out.setdefault(key(item), []).append(item)
    return out


def value_at(factors: Sequence[float], values: Sequence[float], f: float) -> float | None:
    """The value at the grid point ``f`` (the nearest factor, where it is ``f`` within
    1e-9), else None: a grid without that factor."""
    x = np.asarray(factors)
    i = int(np.argmin(np.abs(x - f)))
    return float(values[i]) if math.isclose(float(x[i]), f, abs_tol=1e-9) else None
