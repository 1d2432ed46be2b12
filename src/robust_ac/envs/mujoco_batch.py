"""Batched MuJoCo locomotion: Hopper, Walker2d, HalfCheetah, InvertedPendulum (gymnasium v5).

Each class steps many copies of one of gymnasium's v5 MuJoCo envs at once through MuJoCo's own
batched stepping (``mujoco.batch.Batch``: the simulations run on a thread pool with the GIL
released, bit-identical to a loop over one ``MjData`` each), on the model file gymnasium ships.
What is reproduced from gymnasium's ``*_v5.py`` (docs/method.md §7): the observation
(``qpos`` without the x position, ``qvel``, clipped to ±10 for Hopper and Walker2d), the reward
(the forward reward from the x displacement over ``frame_skip · timestep``, the healthy reward,
the control cost of the unclipped action), the termination (the healthy bounds), the time limit
of 1000 steps (a truncation) and the reset noise, with gymnasium's keyword arguments and
defaults. The tests compare every transition with gymnasium's env.

A state is a float64 row ``(qpos, qvel, clock)``, or, for a row that carries its physics,
``(qpos, qvel, parameters in PARAMS order, clock)`` (as every physical env's,
``robust_ac.envs.physical``: the physics travels with the row through slicing, storing and
the fresh start of an ended episode). A step loads each row into its simulation with the
solver's warm start cleared, so a transition is a function of the row and the action alone
(gymnasium's env keeps the warm start of its previous step: the difference is at rounding
level, ~1e-16).

Physical parameters, in the units and with the meaning of the robust-RL suites whose boxes
``configs/perturb/`` holds (M2TD3, RRLS): ``<body>mass`` is ``model.body_mass`` of that body
(kg; its inertia and the model's derived constants are left as they are, as both suites
leave them); ``worldfriction`` is the sliding friction of the geoms that take the model
file's default friction (M2TD3 edits the default class: the floor alone in Hopper and
Walker2d, whose body geoms set their own, every geom in HalfCheetah). A contact's friction is
the larger of its two geoms', so on Hopper a ``worldfriction`` below the foot's 2.0 leaves the
foot's contacts as they were (measured in the tests); ``friction_scale`` multiplies every
geom's sliding friction (nominal 1), which moves every contact's friction by that factor.
Every value must be a finite number > 0.

Domain randomisation: ``randomize={name: (low, high), ...}`` makes ``reset`` draw each copy's
parameters uniformly from the box (rows that carry them), and every fresh start of an ended
episode draws them again.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from robust_ac.envs.physical import POSITIVE, PhysicalEnv, finish_step
from robust_ac.envs.protocol import Transition


def assets_dir() -> Path:
    """gymnasium's MuJoCo model files (found without importing its MuJoCo module)."""
    return Path(gym.__file__).parent / "envs" / "mujoco" / "assets"


def default_friction_geoms(xml_path: Path) -> tuple[str, ...]:
    """The names of the geoms of a model file that set no friction of their own (they take
    the default class's: what M2TD3's ``worldfriction`` moves)."""
    root = ET.parse(xml_path).getroot()
    names = []
    for geom in root.iter("geom"):
        if geom.get("name") is None:
            continue  # the geoms under <default> have no name
        if geom.get("class") is not None:
            raise ValueError(f"{xml_path.name}: geom {geom.get('name')!r} has a class; only "
                             "models whose geoms take the top default class are supported")
        if geom.get("friction") is None:
            names.append(str(geom.get("name")))
    return tuple(names)


def check_box(env_name: str, box: Mapping[str, Any], names: Sequence[str]) -> dict[str, tuple[
        float, float]]:
    """A randomisation box ``{name: [low, high]}`` checked: known names, two finite numbers
    ``0 < low <= high`` each (``ValueError``, one line, otherwise)."""
    out: dict[str, tuple[float, float]] = {}
    for key, pair in box.items():
        if key not in names:
            raise ValueError(f"{env_name}: randomize: unknown parameter {key!r}; allowed: "
                             f"{', '.join(names)}")
        try:
            low, high = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"{env_name}: randomize.{key}={pair!r} is not allowed: must be "
                             "[low, high], two numbers") from None
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
            raise ValueError(f"{env_name}: randomize.{key}={[low, high]!r} is not allowed: "
                             "must be [low, high] with 0 < low <= high, finite")
        out[str(key)] = (low, high)
    return out


class MujocoBatchedEnv(PhysicalEnv):
    """What the four envs share: the model, the batch of simulations, parameters, rows.

    A subclass names its gymnasium id, model file, frame skip, the gymnasium keyword
    arguments it takes (``KWARGS``, gymnasium's defaults), its mass parameters (``MASSES``:
    parameter name -> body name) and implements ``_rewards_terminated`` and ``observe``.
    It implements ``robust_ac.envs.protocol.Perturbable``.
    """

    xml_file: ClassVar[str]
    frame_skip: ClassVar[int]
    KWARGS: ClassVar[dict[str, Any]]
    MASSES: ClassVar[dict[str, str]]  # parameter -> body
    FRICTION: ClassVar[bool] = True  # worldfriction and friction_scale (contacts exist)
    clip_velocity: ClassVar[float | None] = None  # the observation's |qvel| bound

    def __init__(self, gamma: float = 0.99, generator: torch.Generator | None = None,
                 device: Any = "cpu", max_episode_steps: int | None = 1000,
                 carry_physics: bool = False, randomize: Mapping[str, Any] | None = None,
                 threads: int | None = None, kwargs: Mapping[str, Any] | None = None,
                 **params: float) -> None:
        import mujoco

        given = dict(kwargs or {})
        unknown = sorted(set(given) - set(self.KWARGS))
        if unknown:
            raise ValueError(f"{self.name}: unknown keyword argument {unknown[0]!r}; allowed: "
                             f"{', '.join(self.KWARGS)} (gymnasium's)")
        self.kwargs: dict[str, Any] = {**self.KWARGS, **given}
        path = assets_dir() / self.xml_file
        self.model = mujoco.MjModel.from_xml_path(str(path))
        m = self.model
        self.nq, self.nv, self.nu = int(m.nq), int(m.nv), int(m.nu)
        self.STATE_DIM = self.nq + self.nv  # type: ignore[misc]  # per model: a row's physical part
        self.dt = float(m.opt.timestep) * self.frame_skip  # gymnasium's env.dt
        self._body_ids = [m.body(body).id for body in self.MASSES.values()]
        self._friction0 = m.geom_friction[:, 0].copy()
        self._world_geoms = [m.geom(g).id for g in default_friction_geoms(path)]
        self.threads = (min(os.cpu_count() or 1, 8) if threads is None else int(threads))
        self._batch: Any = None
        self._views: dict[str, np.ndarray] = {}
        self.randomize: dict[str, tuple[float, float]] = {}
        super().__init__(gamma, generator, device, max_episode_steps, params,
                         carry_physics or bool(randomize))
        self.randomize = check_box(self.name, randomize or {}, self.PARAMS)

    # ------------------------------------------------------------------ the model's values
    @classmethod
    def param_list(cls) -> tuple[str, ...]:
        return (("worldfriction", "friction_scale") if cls.FRICTION else ()) + tuple(cls.MASSES)

    @property
    def PARAMS(self) -> tuple[str, ...]:  # type: ignore[override]
        return self.param_list()

    @property
    def DEFAULTS(self) -> dict[str, float]:  # type: ignore[override]
        """The model file's values (the nominal physics)."""
        out: dict[str, float] = {}
        if self.FRICTION:
            values = {float(self._friction0[g]) for g in self._world_geoms}
            assert len(values) == 1, "the default-friction geoms differ"
            out["worldfriction"] = values.pop()
            out["friction_scale"] = 1.0
        m = self.model
        out.update({k: float(m.body_mass[i]) for k, i in zip(self.MASSES, self._body_ids,
                                                              strict=True)})
        return out

    @property
    def RULES(self) -> dict[str, str]:  # type: ignore[override]
        return dict.fromkeys(self.PARAMS, POSITIVE)

    def _spaces(self) -> tuple[gym.Space, gym.Space]:
        """gymnasium's spaces: the actuators' control range, an unbounded float64 Box."""
        lo, hi = self.model.actuator_ctrlrange.astype(np.float32).T
        width = int(self.observe(torch.zeros(1, self.STATE_DIM + 1,
                                             dtype=torch.float64)).shape[1])
        return (gym.spaces.Box(-np.inf, np.inf, (width,), np.float64),
                gym.spaces.Box(lo, hi, dtype=np.float32))

    @property
    def obs_dim(self) -> int:  # type: ignore[override]
        return int(self.observation_space.shape[0])  # type: ignore[index]

    def perturbed(self, **params: float) -> MujocoBatchedEnv:
        """A new env like this one (discount, device, time limit, keyword arguments,
        ``carry_physics``, threads) with these parameters, every other one as this env's,
        without randomisation, and with a generator of its own."""
        cls: Any = type(self)
        made: MujocoBatchedEnv = cls(gamma=self.gamma, device=self.device,
                                     max_episode_steps=self.max_episode_steps,
                                     carry_physics=self.carry_physics, threads=self.threads,
                                     kwargs=self.kwargs, **{**self.params, **params})
        return made

    def without_physics(self, states: Tensor) -> Tensor:
        """Plain rows ``(qpos, qvel, clock)`` of ``states`` (stepped with the env's values)."""
        if not self.carries(states):
            return states
        return torch.cat([states[:, : self.STATE_DIM], states[:, -1:]], dim=1)

    # ------------------------------------------------------------------ the batch
    def _simulations(self, n: int) -> Any:
        """A batch of at least ``n`` simulations (made anew, twice as large, when too small)."""
        import mujoco.batch

        if self._batch is None or self._batch.nsim < n:
            size = max(n, 2 * (self._batch.nsim if self._batch is not None else 0))
            batch = mujoco.batch.Batch(self.model, size, nthread=self.threads)
            self._views = {k: batch.bind(k) for k in ("qpos", "qvel", "ctrl",
                                                       "qacc_warmstart", "time")}
            if self.FRICTION:
                self._views["geom_friction"] = batch.expand("geom_friction")
            if self.MASSES:
                self._views["body_mass"] = batch.expand("body_mass")
            self._batch = batch
        return self._batch

    def _write_physics(self, n: int, values: np.ndarray) -> None:
        """Give simulations ``0..n-1`` the parameters ``values`` (n, len(PARAMS))."""
        names = self.PARAMS
        if self.FRICTION:
            friction = np.broadcast_to(self._friction0, (n, self._friction0.shape[0])).copy()
            friction[:, self._world_geoms] = values[:, names.index("worldfriction"), None]
            friction *= values[:, names.index("friction_scale"), None]
            self._views["geom_friction"][:n, :, 0] = friction
        if self.MASSES:
            first = len(names) - len(self.MASSES)
            self._views["body_mass"][np.arange(n)[:, None], self._body_ids] = values[:, first:]

    def _simulate(self, qpos_qvel: np.ndarray, actions: np.ndarray, physics: np.ndarray
                  ) -> np.ndarray:
        """``frame_skip`` MuJoCo steps of every row from ``(qpos, qvel)`` with the controls
        ``actions`` and the parameters ``physics``: the successors' ``(qpos, qvel)``."""
        n = qpos_qvel.shape[0]
        batch = self._simulations(n)
        v = self._views
        v["qpos"][:n] = qpos_qvel[:, : self.nq]
        v["qvel"][:n] = qpos_qvel[:, self.nq:]
        v["ctrl"][:n] = actions
        v["qacc_warmstart"][:n] = 0.0
        v["time"][:n] = 0.0
        self._write_physics(n, physics)
        ids = None if n == batch.nsim else np.arange(n, dtype=np.int32)
        batch.step(ids, nstep=self.frame_skip)
        return np.concatenate([v["qpos"][:n], v["qvel"][:n]], axis=1)

    # ------------------------------------------------------------------ protocol
    def _initial(self, size: int) -> Tensor:
        """``qpos0 + U(-s, s)`` and ``U(-s, s)`` (``s``: reset_noise_scale), gymnasium's."""
        s = float(self.kwargs["reset_noise_scale"])
        qpos0 = torch.as_tensor(self.model.qpos0, dtype=torch.float64, device=self.device)
        noise = -s + (s - -s) * self._uniform(size, self.STATE_DIM)
        return torch.cat([qpos0 + noise[:, : self.nq], noise[:, self.nq:]], dim=1)

    def _draw_physics(self, size: int) -> Tensor:
        """``(size, len(PARAMS))``: the env's values, the randomised ones drawn uniformly."""
        values = torch.tensor([self.params[k] for k in self.PARAMS], dtype=torch.float64,
                              device=self.device).expand(size, -1).clone()
        for key, (low, high) in self.randomize.items():
            values[:, self.PARAMS.index(key)] = low + (high - low) * self._uniform(size, 1)[:, 0]
        return values

    def reset(self, size: int) -> Tensor:
        """``size`` initial states (gymnasium's distribution), clock 0: plain rows, or rows
        that carry the env's parameters (``carry_physics``), drawn from the box where the env
        randomises."""
        phys = self._initial(size)
        if not self.carry_physics:
            return torch.cat([phys, phys.new_zeros(size, 1)], dim=1)
        return torch.cat([phys, self._draw_physics(size), phys.new_zeros(size, 1)], dim=1)

    def _plain_reset(self, size: int) -> Tensor:
        phys = self._initial(size)
        return torch.cat([phys, phys.new_zeros(size, 1)], dim=1)

    def _restart(self, rows: Tensor) -> Tensor:
        """Carrying rows whose episode ended, restarted: a fresh ``s0 ~ ρ``, clock 0, their
        parameters kept (drawn again where the env randomises)."""
        out = rows.clone()
        out[:, : self.STATE_DIM] = self._initial(rows.shape[0])
        if self.randomize:
            out[:, self.STATE_DIM:-1] = self._draw_physics(rows.shape[0])
        out[:, -1] = 0.0
        return out

    def _rewards_terminated(self, before: Tensor, after: Tensor, actions: Tensor
                            ) -> tuple[Tensor, Tensor]:
        """gymnasium's reward and termination from the physical rows before and after."""
        raise NotImplementedError

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        """One step of every copy (``frame_skip`` MuJoCo steps, all copies at once on the
        batch's threads); ended episodes restart at a fresh ``s0 ~ ρ`` (a row that carries its
        physics keeps it, or draws it again where the env randomises)."""
        self._check_actions(states, actions)
        carrying = self.carries(states)
        d = self.STATE_DIM
        rows = states.detach().to("cpu", torch.float64)
        acts = actions.detach().to("cpu", torch.float64).reshape(rows.shape[0], self.nu)
        if carrying:
            physics = rows[:, d:-1].numpy()
        else:
            physics = np.broadcast_to(np.array([self.params[k] for k in self.PARAMS]),
                                      (rows.shape[0], len(self.PARAMS)))
        after = torch.from_numpy(self._simulate(rows[:, :d].numpy(), acts.numpy(), physics))
        rewards, terminated = self._rewards_terminated(rows[:, :d], after, acts)
        final = rows.clone()
        final[:, :d] = after
        final[:, -1] += 1.0
        dev = self.device
        if carrying:
            return finish_step(final.to(dev), rewards.to(dev), terminated.to(dev),
                               self.max_episode_steps, self.reset, restart=self._restart)
        return finish_step(final.to(dev), rewards.to(dev), terminated.to(dev),
                           self.max_episode_steps, self._plain_reset)

    def _check_actions(self, states: Tensor, actions: Tensor) -> None:
        """``ValueError`` unless there is one action of ``nu`` numbers per state."""
        if actions.shape[0] != states.shape[0] or actions.reshape(
                actions.shape[0], -1).shape[1] != self.nu:
            raise ValueError(f"{self.name}: actions of shape {tuple(actions.shape)} for "
                             f"{states.shape[0]} states; allowed: ({states.shape[0]}, "
                             f"{self.nu})")

    def _ctrl_cost(self, actions: Tensor) -> Tensor:
        """``ctrl_cost_weight · Σ a²`` of the unclipped action, gymnasium's control cost."""
        return self.kwargs["ctrl_cost_weight"] * (actions * actions).sum(1)

    def _x_velocity(self, before: Tensor, after: Tensor) -> Tensor:
        return (after[:, 0] - before[:, 0]) / self.dt

    def observe(self, states: Tensor) -> Tensor:
        """gymnasium's ``_get_obs``: ``qpos`` (without the x position unless
        ``exclude_current_positions_from_observation=False``) and ``qvel`` (clipped to
        ±``clip_velocity`` where the env clips), float64 ``(B, obs_dim)``."""
        qpos = states[:, : self.nq]
        qvel = states[:, self.nq: self.nq + self.nv]
        if self.kwargs.get("exclude_current_positions_from_observation", False):
            qpos = qpos[:, 1:]
        if self.clip_velocity is not None:
            qvel = qvel.clamp(-self.clip_velocity, self.clip_velocity)
        return torch.cat([qpos, qvel], dim=1).to(torch.float64)

    def __repr__(self) -> str:
        box = f", randomize={self.randomize}" if self.randomize else ""
        return (f"{type(self).__name__}({self.name}, max_episode_steps="
                f"{self.max_episode_steps}{box})")


_LOCOMOTION = {"forward_reward_weight": 1.0, "ctrl_cost_weight": 1e-3, "healthy_reward": 1.0,
               "terminate_when_unhealthy": True, "reset_noise_scale": 5e-3,
               "exclude_current_positions_from_observation": True}


class _Walking(MujocoBatchedEnv):
    """Hopper and Walker2d: forward reward + healthy reward - control cost, ends unhealthy."""

    clip_velocity = 10.0
    can_terminate = True

    def _healthy(self, after: Tensor) -> Tensor:
        raise NotImplementedError

    def _rewards_terminated(self, before: Tensor, after: Tensor, actions: Tensor
                            ) -> tuple[Tensor, Tensor]:
        k = self.kwargs
        healthy = self._healthy(after)
        forward = k["forward_reward_weight"] * self._x_velocity(before, after)
        rewards = (forward + healthy.to(torch.float64) * k["healthy_reward"]) - \
            self._ctrl_cost(actions)
        terminated = ~healthy if k["terminate_when_unhealthy"] else torch.zeros_like(healthy)
        return rewards, terminated


class BatchedHopper(_Walking):
    """Hopper-v5 (``hopper.xml``, frame skip 4, RK4 at 2 ms). Healthy: every entry of
    ``(qpos, qvel)[2:]`` within ``healthy_state_range``, the height ``qpos[1]`` within
    ``healthy_z_range``, the angle ``qpos[2]`` within ``healthy_angle_range`` (open bounds)."""

    name = "Hopper-v5"
    xml_file = "hopper.xml"
    frame_skip = 4
    KWARGS: ClassVar[dict[str, Any]] = {
        **_LOCOMOTION, "healthy_state_range": (-100.0, 100.0),
        "healthy_z_range": (0.7, math.inf), "healthy_angle_range": (-0.2, 0.2)}
    MASSES: ClassVar[dict[str, str]] = {"torsomass": "torso", "thighmass": "thigh",
                                        "legmass": "leg", "footmass": "foot"}

    def _healthy(self, after: Tensor) -> Tensor:
        k = self.kwargs
        z, angle, state = after[:, 1], after[:, 2], after[:, 2:]
        (lo_s, hi_s), (lo_z, hi_z), (lo_a, hi_a) = (
            k["healthy_state_range"], k["healthy_z_range"], k["healthy_angle_range"])
        return (((lo_s < state) & (state < hi_s)).all(1) & (lo_z < z) & (z < hi_z)
                & (lo_a < angle) & (angle < hi_a))


class BatchedWalker2d(_Walking):
    """Walker2d-v5 (``walker2d_v5.xml``: both feet's friction 1.9, frame skip 4). Healthy:
    the height ``qpos[1]`` within ``healthy_z_range`` and the angle ``qpos[2]`` within
    ``healthy_angle_range`` (open bounds)."""

    name = "Walker2d-v5"
    xml_file = "walker2d_v5.xml"
    frame_skip = 4
    KWARGS: ClassVar[dict[str, Any]] = {**_LOCOMOTION, "healthy_z_range": (0.8, 2.0),
                                        "healthy_angle_range": (-1.0, 1.0)}
    MASSES: ClassVar[dict[str, str]] = {
        "torsomass": "torso", "thighmass": "thigh", "legmass": "leg", "footmass": "foot",
        "leftthighmass": "thigh_left", "leftlegmass": "leg_left", "leftfootmass": "foot_left"}

    def _healthy(self, after: Tensor) -> Tensor:
        (lo_z, hi_z), (lo_a, hi_a) = (self.kwargs["healthy_z_range"],
                                      self.kwargs["healthy_angle_range"])
        z, angle = after[:, 1], after[:, 2]
        return (lo_z < z) & (z < hi_z) & (lo_a < angle) & (angle < hi_a)


class BatchedHalfCheetah(MujocoBatchedEnv):
    """HalfCheetah-v5 (frame skip 5, Euler at 10 ms): forward reward - control cost (weight
    0.1), never terminates; reset: ``qpos0 + U(-s, s)``, ``qvel = s · N(0, 1)``, s = 0.1."""

    name = "HalfCheetah-v5"
    xml_file = "half_cheetah.xml"
    frame_skip = 5
    can_terminate = False
    KWARGS: ClassVar[dict[str, Any]] = {
        "forward_reward_weight": 1.0, "ctrl_cost_weight": 0.1, "reset_noise_scale": 0.1,
        "exclude_current_positions_from_observation": True}
    MASSES: ClassVar[dict[str, str]] = {
        "torsomass": "torso", "backthighmass": "bthigh", "backshinmass": "bshin",
        "backfootmass": "bfoot", "forwardthighmass": "fthigh", "forwardshinmass": "fshin",
        "forwardfootmass": "ffoot"}

    def _initial(self, size: int) -> Tensor:
        s = float(self.kwargs["reset_noise_scale"])
        qpos0 = torch.as_tensor(self.model.qpos0, dtype=torch.float64, device=self.device)
        qpos = qpos0 + (-s + (s - -s) * self._uniform(size, self.nq))
        qvel = s * torch.randn(size, self.nv, generator=self.generator, dtype=torch.float64,
                               device=self.device)
        return torch.cat([qpos, qvel], dim=1)

    def _rewards_terminated(self, before: Tensor, after: Tensor, actions: Tensor
                            ) -> tuple[Tensor, Tensor]:
        forward = self.kwargs["forward_reward_weight"] * self._x_velocity(before, after)
        rewards = forward - self._ctrl_cost(actions)
        return rewards, torch.zeros(after.shape[0], dtype=torch.bool)


class BatchedInvertedPendulum(MujocoBatchedEnv):
    """InvertedPendulum-v5 (frame skip 2): reward 1 on every step but the terminating one
    (0), which is where the observation is not finite or ``|qpos[1]| > 0.2``. Observation
    ``(qpos, qvel)``. Its geoms do not collide: masses only (``cartmass``, ``polemass``)."""

    name = "InvertedPendulum-v5"
    xml_file = "inverted_pendulum.xml"
    frame_skip = 2
    can_terminate = True
    FRICTION = False
    KWARGS: ClassVar[dict[str, Any]] = {"reset_noise_scale": 0.01}
    MASSES: ClassVar[dict[str, str]] = {"cartmass": "cart", "polemass": "pole"}

    def _rewards_terminated(self, before: Tensor, after: Tensor, actions: Tensor
                            ) -> tuple[Tensor, Tensor]:
        terminated = ~torch.isfinite(after).all(1) | (after[:, 1].abs() > 0.2)
        return (~terminated).to(torch.float64), terminated


MUJOCO: dict[str, type[MujocoBatchedEnv]] = {
    cls.name: cls for cls in (BatchedHopper, BatchedWalker2d, BatchedHalfCheetah,
                              BatchedInvertedPendulum)}

__all__ = ["MUJOCO", "BatchedHalfCheetah", "BatchedHopper", "BatchedInvertedPendulum",
           "BatchedWalker2d", "MujocoBatchedEnv", "assets_dir", "check_box",
           "default_friction_geoms"]
