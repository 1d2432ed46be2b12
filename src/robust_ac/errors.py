"""The configuration error every layer raises (it imports nothing of the project).

``robust_ac.config`` (the schemas and their checks), the envs (``robust_ac.envs.make``,
``env=npz`` files) and the trainer raise ``ConfigError``; the command line turns it into one
line and exit status 2. It lives here, not in ``robust_ac.config``, so that an env module
can raise it without importing the config schemas (which read an ``env=npz`` file's
discount through ``robust_ac.envs.npz``).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """An invalid configuration value; the message names the key and the allowed range."""


__all__ = ["ConfigError"]
