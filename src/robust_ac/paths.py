"""Where the project's YAML configs are, for every module that composes them (the command
line tools of ``robust_ac.tools``, the scripts, the tests), and the resolvers of the run
directory's name they use: ``${uid:}`` (``hydra.run.dir``, ``hydra.sweep.dir``) and
``${safe_name:...}`` (``hydra.run.dir``, ``hydra.sweep.subdir``)."""

from __future__ import annotations

import re
import secrets
from pathlib import Path

from omegaconf import OmegaConf

# ${uid:}: a random suffix, the same everywhere in one composed config (Hydra copies the
# resolver cache into every job of a sweep, so the sweep dir is one dir)
OmegaConf.register_new_resolver("uid", lambda: secrets.token_hex(2), use_cache=True,
                                replace=True)

UNSAFE = re.compile(r"[^A-Za-z0-9._=,+-]")  # what some file system refuses in a name


def safe_name(name: object) -> str:
    """``name`` with every character outside ``[A-Za-z0-9._=,+-]`` replaced by ``_``
    (``:`` of ``env.name=module:EnvId``, ``/ \\ * ? " < > |``, spaces): a directory name that
    every file system takes; a name that is already safe is returned unchanged."""
    return UNSAFE.sub("_", str(name))


# ${safe_name:...}: the run dir's name from the overrides (algo, env, R, seed), made safe
OmegaConf.register_new_resolver("safe_name", safe_name, replace=True)


def config_dir() -> str:
    """``configs/`` of a source checkout (editable install), else the copy in the wheel."""
    checkout = Path(__file__).resolve().parents[2] / "configs"
    if (checkout / "config.yaml").exists():
        return str(checkout)
    return str(Path(__file__).resolve().parent / "conf")


CONFIG_DIR = config_dir()

__all__ = ["CONFIG_DIR", "UNSAFE", "config_dir", "safe_name"]
