"""What a run needs in memory and on disk, estimated from its config before anything is
built, and the check ``robust-ac-train`` makes of it against the memory available here."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robust_ac.errors import ConfigError

MiB, GiB = 1024**2, 1024**3
BASE_BYTES = 270 * MiB  # a small run's peak RSS: python, torch, gymnasium, tensorboard
P_COPIES = 6  # peak RSS ~ BASE + 6 dense P + 2 n x n (measured at G(1000,6), G(2000,6))
WARN_BYTES = 2 * GiB  # warn above this or above half of MemAvailable


@dataclass(frozen=True)
class Footprint:
    """What a run needs, estimated before anything is built."""

    memory: int  # peak resident bytes
    disk: int  # bytes written into the run dir
    what: str  # the model it was estimated from ("" when there is nothing large)


def human_bytes(n: float) -> str:
    """A size as a person reads it: ``0.3 GB`` from a tenth of a GiB up, else ``16 MB``."""
    return f"{n / GiB:.1f} GB" if n >= GiB / 10 else f"{n / MiB:.0f} MB"


def footprint(cfg: Any) -> Footprint:
    """Memory and disk of a run: a Garnet keeps its dense ``P`` (n·A·n float64) in about
    ``P_COPIES`` copies (model, simulator, evaluator, mdp.npz) plus the solver's n×n
    matrices; every other env is small."""
    env = cfg.env
    if env.get("kind") != "garnet":
        return Footprint(BASE_BYTES, 16 * MiB, "")
    n, A = int(env.n_states), int(env.n_actions)
    dense = 8 * n * A * n
    memory = BASE_BYTES + P_COPIES * dense + 2 * 8 * n * n
    return Footprint(memory, dense + 16 * MiB,
                     f"Garnet G({n},{A}): dense P {human_bytes(dense)}, kept in ~{P_COPIES} "
                     f"copies, plus the solver's {n}x{n}")


def mem_available() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes (``None`` where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(cfg: Any) -> None:
    """Refuse a run whose estimated memory exceeds ``MemAvailable`` (a ``ConfigError``);
    warn on stderr above ``WARN_BYTES`` or half of it (set ``ROBUST_AC_MEMORY_WARN_GB`` to
    move the threshold, ``ROBUST_AC_SKIP_MEMORY_CHECK=1`` to run anyway)."""
    need = footprint(cfg)
    available = mem_available()
    if os.environ.get("ROBUST_AC_SKIP_MEMORY_CHECK") != "1" and available is not None \
            and need.memory > available:
        raise ConfigError(
            f"invalid config: env.n_states={cfg.env.n_states}, env.n_actions="
            f"{cfg.env.n_actions} needs about {human_bytes(need.memory)} of memory "
            f"({need.what}); allowed: at most the {human_bytes(available)} available here "
            "(MemAvailable; ROBUST_AC_SKIP_MEMORY_CHECK=1 runs anyway)")
    warn = float(os.environ.get("ROBUST_AC_MEMORY_WARN_GB", WARN_BYTES / GiB)) * GiB
    if available is not None:
        warn = min(warn, available / 2)
    if need.memory > warn:
        detail = f" ({need.what}); building it takes a while" if need.what else ""
        print(f"warning: this run needs about {human_bytes(need.memory)} of memory{detail}"
              + (f"; {human_bytes(available)} available" if available is not None else ""),
              file=sys.stderr, flush=True)
