"""The range checks of the config schemas (``robust_ac.config``, ``robust_ac.config_envs``):
each raises ``ConfigError`` naming the key, the value and what is allowed."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from robust_ac.errors import ConfigError

NET_DTYPES = ("float32", "float64")  # model.dtype: torch dtypes by name
ENV_FAMILIES = ("tabular", "discrete", "box")  # env.family: the algorithms' defaults per family


def fail(key: str, value: object, allowed: str) -> None:
    raise ConfigError(f"invalid config: {key}={value!r}; allowed: {allowed}")


def check(ok: bool, key: str, value: object, allowed: str) -> None:
    if not ok:
        fail(key, value, allowed)


def is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v)


def check_unit(key: str, v: float) -> None:
    check(is_number(v) and 0.0 <= v < 1.0, key, v, "a number in [0, 1)")


def check_sigma(key: str, v: float) -> None:
    check(is_number(v) and v > 0, key, v, "a number > 0, or inf (the hard min)")


def check_positive(key: str, v: object) -> None:
    check(is_number(v) and v > 0 and math.isfinite(v), key, v, "a positive number")  # type: ignore[operator,arg-type]


def check_seed(key: str, v: object) -> None:
    check(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32, key, v,
          "an integer in [0, 2**32)")


def check_choice(key: str, v: object, choices: tuple[Any, ...]) -> None:
    names = ["null" if c is None else str(c) for c in choices]
    check(v in choices, key, v, ", ".join(names[:-1]) + f" or {names[-1]}")


def check_families(prefix: str, families: dict[str, Any], cls: type) -> None:
    """A ``families`` table names env families only, and in each the keys of ``cls``."""
    keys = {f.name for f in fields(cls)} - {"families", "name"}
    for family, values in families.items():
        check_choice(f"{prefix}families", family, ENV_FAMILIES)
        for key in values:
            check(key in keys, f"{prefix}families.{family}.{key}", values[key],
                  f"a key of {prefix.rstrip('.')} ({', '.join(sorted(keys))})")
