"""Tabular models from ``.npz`` files: ``python train.py env=npz env.path=<file>``.

The format is the one a run writes as ``mdp.npz`` (``TabularMDP.to_numpy``), so a run's model
can be trained again: ``P`` (n, A, n), non-negative, each row summing to at most 1 (the
missing mass is the probability of terminating, docs/method.md §1); ``r`` (n, A); ``rho`` (n,), a
distribution; optionally ``gamma``, a scalar in [0, 1). Other arrays are ignored.

The discount of a run is always the top-level ``gamma``. ``configs/env/npz.yaml`` sets
``env.gamma`` to the file's ``gamma`` (0.9 where it has none) and the top-level ``gamma``
defaults to ``env.gamma``, so the file's discount is used unless ``gamma=...`` is given.
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path

import numpy as np
import torch

from robust_ac.errors import ConfigError
from robust_ac.mdp import TabularMDP

REQUIRED = ("P", "r", "rho")
_TOL = 1e-9  # rows may exceed 1 (and rho miss 1) by round-off only
ALLOWED = ("an .npz archive with P (n, A, n) >= 0 whose rows sum to <= 1, r (n, A), "
           "rho (n,) a distribution and optionally gamma in [0, 1) (a run's mdp.npz)")


def _fail(path: str | os.PathLike[str], problem: str) -> ConfigError:
    return ConfigError(f"invalid config: env.path={str(path)!r} ({problem}); allowed: {ALLOWED}")


def _read(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The arrays of the archive at ``path``; a ``ConfigError`` when it cannot be read."""
    file = Path(path).expanduser()
    if not file.is_file():
        raise _fail(path, "no such file")
    try:
        with file.open("rb") as f:
            magic = f.read(6)
    except OSError as err:
        raise _fail(path, f"unreadable: {err.strerror or err}") from err
    if magic == b"\x93NUMPY":
        raise _fail(path, "a single array (.npy), not an .npz archive")
    if not zipfile.is_zipfile(file):  # np.load would try to unpickle it
        why = ("a truncated or damaged zip archive" if magic.startswith(b"PK") else
               "an empty file" if not magic else "not a zip archive of arrays")
        raise _fail(path, f"not an .npz archive: {why}")
    try:
        data = np.load(file, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        reason = " ".join(str(err).split()) or type(err).__name__
        raise _fail(path, f"unreadable: {reason}") from err
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise _fail(path, "a single array, not an .npz archive")
    try:
        with data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        reason = " ".join(str(err).split()) or type(err).__name__
        raise _fail(path, f"unreadable: {reason}") from err


def _numeric(path: str | os.PathLike[str], name: str, x: np.ndarray) -> np.ndarray:
    if x.dtype.kind not in "biuf":
        raise _fail(path, f"{name} has dtype {x.dtype}, not a number")
    x = x.astype(np.float64)
    if not np.isfinite(x).all():
        raise _fail(path, f"{name} has non-finite entries")
    return x


def _gamma_of(arrays: dict[str, np.ndarray]) -> float | None:
    """The archive's ``gamma`` when it is a finite scalar, else ``None``."""
    g = arrays.get("gamma")
    if g is None or g.size != 1 or g.dtype.kind not in "biuf":
        return None
    value = float(g.reshape(()))
    return value if math.isfinite(value) else None


def file_gamma(path: str) -> float | None:
    """The discount stored in the ``.npz`` at ``path``, or ``None`` (no ``gamma``, or the
    file cannot be read: ``load_npz`` says why). Read by the ``npz_gamma`` config resolver."""
    try:
        return _gamma_of(_read(path))
    except ConfigError:
        return None


def load_npz(path: str | os.PathLike[str], gamma: float | None = None) -> TabularMDP:
    """The ``TabularMDP`` stored at ``path`` (see the module docstring for the format).

    ``gamma`` is the run's discount; ``None`` takes the file's (0.9 where it has none).
    Raises ``ConfigError`` (one line: the file, what is wrong, what is allowed) for a file
    that is missing or unreadable, lacks a key, has wrong shapes, negative entries, rows
    summing above 1 or a ``rho`` that is not a distribution.
    """
    arrays = _read(path)
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise _fail(path, f"no array {', '.join(missing)}; it has {', '.join(arrays) or 'none'}")
    P, r, rho = (_numeric(path, k, arrays[k]) for k in REQUIRED)
    if P.ndim != 3 or P.shape[0] != P.shape[2] or 0 in P.shape:
        raise _fail(path, f"P has shape {P.shape}, not (n, A, n)")
    n, A = P.shape[:2]
    if r.shape != (n, A):
        raise _fail(path, f"r has shape {r.shape}, not (n, A) = {(n, A)}")
    if rho.shape != (n,):
        raise _fail(path, f"rho has shape {rho.shape}, not (n,) = {(n,)}")
    if (P < 0).any():
        s, a, t = np.argwhere(P < 0)[0]
        raise _fail(path, f"P[{s}, {a}, {t}] = {P[s, a, t]:.6g} is negative")
    sums = P.sum(-1)
    if (sums > 1 + _TOL).any():
        s, a = np.unravel_index(int(sums.argmax()), sums.shape)
        raise _fail(path, f"row P[{s}, {a}] sums to {sums[s, a]:.12g} > 1")
    if (rho < 0).any() or abs(rho.sum() - 1.0) > 1e-8:
        raise _fail(path, f"rho is not a distribution (min {rho.min():.6g}, sum "
                          f"{rho.sum():.12g})")
    stored = _gamma_of(arrays)
    if "gamma" in arrays and (stored is None or not 0.0 <= stored < 1.0):
        raise _fail(path, f"gamma = {arrays['gamma']!r} is not a number in [0, 1)")
    discount = (0.9 if stored is None else stored) if gamma is None else float(gamma)
    try:
        return TabularMDP(torch.as_tensor(P), torch.as_tensor(r), discount,
                          torch.as_tensor(rho))
    except ValueError as err:
        raise _fail(path, str(err)) from err
