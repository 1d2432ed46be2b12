"""docs/reference/configuration.md is what scripts/config_reference.py writes from the composed
YAML, and it covers every schema field of every group file."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
from pathlib import Path

from robust_ac import config as schemas

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("config_reference",
                                                  ROOT / "scripts" / "config_reference.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reference_is_generated_from_the_configs() -> None:
    text = (ROOT / "docs" / "reference" / "configuration.md").read_text()
    assert text == _script().render(), "run: python scripts/config_reference.py"


def test_reference_lists_every_schema_field() -> None:
    text = (ROOT / "docs" / "reference" / "configuration.md").read_text()
    groups = {"env.": [*schemas.ENV_SCHEMAS.values()], "model.": [schemas.ModelConfig],
              "eval.": [schemas.EvalConfig],
              "algo.": [schemas.RPGConfig, schemas.ActorCriticConfig, schemas.RARLConfig,
                        schemas.PPOConfig]}
    missing = [f"{prefix}{f.name}" for prefix, classes in groups.items() for cls in classes
               for f in dataclasses.fields(cls) if f"`{prefix}{f.name}`" not in text]
    missing += [f.name for f in dataclasses.fields(schemas.Config)
                if f.name not in ("env", "algo", "model", "eval") and f"`{f.name}`" not in text]
    assert not missing, missing


def test_every_key_has_a_meaning() -> None:
    """Each row of a key table (key, value, meaning) says what its key means: a YAML comment
    beside the key."""
    cells = [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
             for line in (ROOT / "docs" / "reference" / "configuration.md").read_text().splitlines()
             if line.startswith("| `")]
    rows = [c for c in cells if len(c) == 3]
    empty = [key for key, _, meaning in rows if not meaning]
    assert len(rows) > 100 and not empty, empty
