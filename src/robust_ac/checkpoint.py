"""State-dict checkpoints with every RNG state, written atomically (temp file + rename).

A file that cannot be read back (empty, truncated, not written by ``torch.save``, or missing
the keys a run checkpoint has) raises ``CheckpointError``, a ``ConfigError`` whose one-line
message is ``checkpoint <path> is unreadable (<reason>)``; ``why_unreadable`` gives that reason
for any file ``torch.load`` failed on (``robust_ac.policy_io`` says it of a ``policy.pt``).
"""

from __future__ import annotations

import errno
import os
import random
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robust_ac.errors import ConfigError
from robust_ac.run_dir import CHECKPOINT as CHECKPOINT  # the file name, for importers

RUN_KEYS = ("iteration", "wall_s", "rng", "algorithm")  # what the trainer's checkpoints hold


class CheckpointError(ConfigError):
    """A checkpoint that cannot be loaded; the message names the file and the reason."""


def rng_state(generator: torch.Generator) -> dict[str, Any]:
    """The torch, CUDA, numpy, python and simulator-generator RNG states."""
    state: dict[str, Any] = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
                             "python": random.getstate(), "generator": generator.get_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any], generator: torch.Generator) -> None:
    """Restore what ``rng_state`` returned."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    generator.set_state(state["generator"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """``torch.save`` to a temporary file in the same directory, then rename into place; an
    ``OSError`` naming the cause (no space, file too large, ...) when it cannot be written."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        try:
            torch.save(state, tmp)
        except RuntimeError as err:  # torch's C++ writer hides the OS error: find it
            _probe_write(tmp)
            raise OSError(errno.EIO, f"torch.save failed ({str(err).splitlines()[0]})",
                          str(tmp)) from err
        os.replace(tmp, path)
    except BaseException:  # the previous checkpoint stays; no half-written file is left
        tmp.unlink(missing_ok=True)
        raise


def _probe_write(path: Path) -> None:
    """Append a block to ``path`` with Python's I/O: raises the OS error (no space, file
    too large, read-only) that made a write to it fail, if there is one."""
    try:
        with Path(path).open("ab") as f:
            f.write(bytes(1 << 16))
            f.flush()
            os.fsync(f.fileno())
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from err


def why_unreadable(path: Path, err: BaseException) -> str:
    """A short reason ``torch.load`` failed on ``path`` (its own message is often cryptic)."""
    size = path.stat().st_size
    if size == 0:
        return "the file is empty"
    with path.open("rb") as f:
        magic = f.read(2)
    if magic == b"PK":  # torch.save writes a zip archive
        try:
            with zipfile.ZipFile(path) as archive:
                archive.testzip()
        except (zipfile.BadZipFile, OSError, EOFError):
            return f"a truncated or damaged torch.save archive of {size} bytes"
    elif magic[:1] != b"\x80":  # neither a zip archive nor a legacy pickle
        return f"{size} bytes that torch.save did not write"
    detail = " ".join(str(err).split())[:200]
    return f"{type(err).__name__}: {detail}" if detail else type(err).__name__


def load_checkpoint(path: Path, required: Iterable[str] = ()) -> dict[str, Any]:
    """Load a checkpoint written by ``save_checkpoint`` (state dicts and RNG states only).

    Raises ``FileNotFoundError`` when there is no file and ``CheckpointError`` when it cannot
    be read or lacks one of the ``required`` keys (``RUN_KEYS`` for a run's checkpoint).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # pickle, zip and torch errors of every kind
        raise CheckpointError(f"checkpoint {path} is unreadable "
                              f"({why_unreadable(path, err)})") from err
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path} is unreadable (it holds a "
                              f"{type(state).__name__}, not a checkpoint dict)")
    missing = [k for k in required if k not in state]
    if missing:
        raise CheckpointError(f"checkpoint {path} is unreadable (not a run checkpoint: no "
                              f"{', '.join(missing)})")
    return state
