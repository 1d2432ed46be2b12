"""Where the project's YAML configs are, for every module that composes them (the command
line, ``robust_ac.diagnose``, ``robust_ac.perturb``) without importing ``robust_ac.cli``."""

from __future__ import annotations

from pathlib import Path


def config_dir() -> str:
    """``configs/`` of a source checkout (editable install), else the copy in the wheel."""
    checkout = Path(__file__).resolve().parents[2] / "configs"
    if (checkout / "config.yaml").exists():
        return str(checkout)
    return str(Path(__file__).resolve().parent / "conf")


CONFIG_DIR = config_dir()

__all__ = ["CONFIG_DIR", "config_dir"]
