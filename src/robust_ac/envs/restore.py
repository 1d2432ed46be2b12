"""``RestoreError``: an env that cannot be put in a given state (the gym adapter's slow path).

Raised by the state strategies of ``robust_ac.envs.gym_adapter`` (``ClassicState``) and
``robust_ac.envs.mujoco_state`` (``MujocoState``); ``robust_ac.envs.make`` reports it as a
config error. Its own module, so that neither strategy module imports the other.
"""

from __future__ import annotations


class RestoreError(ValueError):
    """The env cannot be put in a given state (no settable ``unwrapped.state``)."""


__all__ = ["RestoreError"]
