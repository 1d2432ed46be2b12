"""The perturbation grids of ``configs/perturb``: which physical parameter (or two) moves, over
which values.

A grid file holds ``env`` (the gymnasium id it is for), ``param`` with ``values`` or
``linspace: [start, stop, num]`` (both ends kept), ``scale`` (values as factors of the run's
own value), or ``params: {a: [start, stop, num], b: [...]}`` for a 2-D grid. ``load_grid``
reads one by name, ``grid_axes`` gives the values of each axis; every error is a
``ConfigError`` of one line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from robust_ac.errors import ConfigError
from robust_ac.evaluation import perturbed
from robust_ac.paths import CONFIG_DIR

GRID_KEYS = ("env", "param", "values", "linspace", "scale", "params")


def is_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def linspace(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, both ends included (numpy's
    ``linspace``; ``arange`` would silently drop the upper bound)."""
    try:
        return perturbed.linspace(start, stop, num)
    except ValueError as err:
        raise ConfigError(f"invalid config: {err}") from None


def grid_dir() -> Path:
    """``configs/perturb`` (or its copy in the wheel)."""
    return Path(CONFIG_DIR) / "perturb"


def grids() -> list[str]:
    """The names of the standard grids."""
    return sorted(p.stem for p in grid_dir().glob("*.yaml"))


def load_grid(name: str) -> dict[str, Any]:
    """A grid file of ``configs/perturb`` as a dict (``ConfigError`` for an unknown name)."""
    path = grid_dir() / f"{name}.yaml"
    if not name or "/" in name or not path.is_file():
        raise ConfigError(f"invalid config: grid={name!r}; allowed: {', '.join(grids())}")
    data = yaml.safe_load(path.read_text()) or {}
    extra = sorted(set(data) - set(GRID_KEYS))
    if extra:
        raise ConfigError(f"invalid config: grid={name!r} has unknown keys {extra}; "
                          f"allowed: {', '.join(GRID_KEYS)}")
    return dict(data)


def grid_axes(spec: dict[str, Any], name: str) -> dict[str, list[float]]:
    """The absolute values of each axis of a grid file: ``params: {name: [start, stop,
    num], ...}`` (one or two axes, ``linspace``: both ends) or ``param`` with ``values`` /
    ``linspace`` (one axis)."""
    if spec.get("params") is None:
        return {str(spec.get("param")): values_of(spec)}
    params = spec["params"]
    if not isinstance(params, dict) or not 1 <= len(params) <= 2:
        raise ConfigError(f"invalid config: grid={name!r}: params={params!r}; allowed: one or "
                          "two {name: [start, stop, num]}")
    return {str(k): values_of({"linspace": v}) for k, v in params.items()}


def values_of(spec: dict[str, Any]) -> list[float]:
    """The grid's values from ``values`` or ``linspace``."""
    if spec.get("values") is not None and spec.get("linspace") is not None:
        raise ConfigError("invalid config: values= and linspace= both given; allowed: one")
    if spec.get("linspace") is not None:
        ls = spec["linspace"]
        if not isinstance(ls, list) or len(ls) != 3 or not all(is_number(x) for x in ls[:2]):
            raise ConfigError(f"invalid config: linspace={ls!r}; allowed: [start,stop,num]")
        return linspace(ls[0], ls[1], ls[2])
    vals = spec.get("values")
    if vals is None:
        raise ConfigError("invalid config: no values; allowed: values=[v1,v2,...], "
                          "linspace=[start,stop,num] or grid=<name>")
    vals = vals if isinstance(vals, list) else [vals]
    if not vals or not all(is_number(v) for v in vals):
        raise ConfigError(f"invalid config: values={vals!r}; allowed: a list of finite numbers")
    return [float(v) for v in vals]


__all__ = ["GRID_KEYS", "grid_axes", "grid_dir", "grids", "is_number", "linspace",
           "load_grid", "values_of"]
