"""Where the project's YAML configs are, for every module that composes them (the command
line tools of ``robust_ac.tools``, the scripts, the tests), and the ``${uid:}`` resolver they
use (``hydra.run.dir``, ``hydra.sweep.dir``)."""

from __future__ import annotations

import secrets
from pathlib import Path

from omegaconf import OmegaConf

# ${uid:}: a random suffix, the same everywhere in one composed config (Hydra copies the
# resolver cache into every job of a sweep, so the sweep dir is one dir)
OmegaConf.register_new_resolver("uid", lambda: secrets.token_hex(2), use_cache=True,
                                replace=True)


def config_dir() -> str:
    """``configs/`` of a source checkout (editable install), else the copy in the wheel."""
    checkout = Path(__file__).resolve().parents[2] / "configs"
    if (checkout / "config.yaml").exists():
        return str(checkout)
    return str(Path(__file__).resolve().parent / "conf")


CONFIG_DIR = config_dir()

__all__ = ["CONFIG_DIR", "config_dir"]
