"""gymnasium's MuJoCo envs on the slow path (``GymBatchedEnv``): a state is ``qpos``, ``qvel``.

Needs the optional extra ``[mujoco]`` (the ``mujoco`` package and ``imageio``, which
gymnasium's MuJoCo module imports). ``GymBatchedEnv`` picks ``MujocoState`` for any env whose
unwrapped env is a ``gymnasium.envs.mujoco.MujocoEnv``; this module imports ``mujoco`` only
then.

A row is ``data.qpos`` followed by ``data.qvel`` (float64, ``nq + nv`` wide). It is put back
with the env's own ``set_state(qpos, qvel)`` (which runs ``mj_forward``, so that everything
derived from the state, and hence ``_get_obs()``, is that of the row), followed by
``mj_rnePostConstraint`` (the env's step runs it too: contact forces such as ``cfrc_ext``),
and with the solver's warm start cleared, so that a step is a function of the row alone and
not of the rows stepped before (its effect is at rounding level: ~1e-15 on InvertedPendulum
at its joint limits). ``data.time`` is not part of the row (no gymnasium MuJoCo env depends
on it). Models with actuator activations (``model.na > 0``) are refused: ``qpos``, ``qvel``
would not be their whole state (no gymnasium MuJoCo env has any).

One caveat for envs whose observation reads derived quantities (Ant's contact forces,
Humanoid's ``cinert``, Reacher's body positions, InvertedDoublePendulum's constraint
forces...): after ``mj_step`` gymnasium's observation has them at the last substep's start,
whereas ``observe`` of the stepped row computes them at the row. For envs observing ``qpos``
and ``qvel`` only (InvertedPendulum, Hopper, Walker2d, HalfCheetah, Swimmer) the two agree
exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robust_ac.envs.restore import RestoreError


class MujocoState:
    """Read and put the ``qpos``/``qvel`` state of a gymnasium ``MujocoEnv`` (unwrapped)."""

    def __init__(self, name: str, env: Any) -> None:
        import mujoco

        self._mujoco = mujoco
        model = env.model
        if model.na > 0:
            raise RestoreError(f"env {name!r} cannot be restored from qpos and qvel: its MuJoCo "
                               f"model has {model.na} actuator activations (model.na > 0)")
        self.nq, self.nv = int(model.nq), int(model.nv)
        env.reset(seed=0)  # like ClassicState: the stepping env starts from a reset
        self.width = self.nq + self.nv

    def read(self, env: Any) -> np.ndarray:
        return np.concatenate([env.data.qpos, env.data.qvel]).astype(np.float64)

    def put(self, env: Any, row: np.ndarray) -> None:
        row = np.asarray(row, dtype=np.float64)
        env.data.qacc_warmstart[:] = 0.0
        env.set_state(row[:self.nq], row[self.nq:self.width])  # runs mj_forward
        self._mujoco.mj_rnePostConstraint(env.model, env.data)


__all__ = ["MujocoState"]
