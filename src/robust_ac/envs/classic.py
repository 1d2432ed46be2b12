"""Batched classic-control environments in torch: CartPole, Acrobot, MountainCar, Pendulum.

Each class steps many copies of one gymnasium classic-control env at once with float64 tensor
ops and reproduces gymnasium's dynamics, rewards, termination rules and initial distribution
(``gymnasium.envs.classic_control``, v1.x): the same formulas in the same order of operations,
so results agree with gymnasium's to rounding (its ``sin``/``cos`` are numpy's, ours torch's;
the arithmetic is otherwise identical). A state is a float64 row holding gymnasium's
``unwrapped.state`` and, last, the number of steps elapsed in the episode (docs/method.md §5).

Physical parameters (perturbation studies). The env's own values are floats, set at
construction or with ``set_params``; a plain row ``(physical state, clock)`` is stepped with
them. A row may also carry its own physics: ``(physical state, parameters in PARAMS order,
clock)``, made by ``with_physics`` (or by ``reset`` where the env was built with
``carry_physics=True``). Such a row keeps its parameters wherever it goes (a batch that
shrinks, is re-ordered or concatenated, a stored state put back later, the fresh start of a
copy whose episode ended), so nothing is matched to copies by position. At the env's values a
plain row and a carrying row step to the same physical state, bit for bit. The rule for
allowed values: every value must be finite; masses and lengths must be > 0 (the dynamics
divide by them, or a non-positive one has no physical meaning); gravity and force magnitudes
must be >= 0 (0 means none; a negative one would reverse the physics rather than perturb it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium.envs.classic_control.acrobot import AcrobotEnv
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv
from gymnasium.envs.classic_control.pendulum import PendulumEnv
from torch import Tensor

from robust_ac.envs.protocol import Transition

Param = float | Tensor

_POSITIVE = "positive"
_NONNEGATIVE = "nonnegative"
_ALLOWED = {_POSITIVE: "a finite number > 0", _NONNEGATIVE: "a finite number >= 0"}


def finish_step(final: Tensor, rewards: Tensor, terminated: Tensor,
                max_episode_steps: int | None, reset: Callable[[int], Tensor],
                truncated: Tensor | None = None,
                restart: Callable[[Tensor], Tensor] | None = None) -> Transition:
    """The ``Transition`` of successors ``final`` (clock already advanced, last column):
    truncated where the clock reached ``max_episode_steps`` (or ``truncated`` says so) and
    the episode did not terminate; the ended rows of ``next_states`` replaced by
    ``reset(number of ended rows)`` (or by ``restart(the ended rows of final)``, which may
    keep some of their columns), so random numbers are drawn for those rows only."""
    if max_episode_steps is not None:
        at_limit = final[:, -1] >= max_episode_steps
        truncated = at_limit if truncated is None else truncated | at_limit
    if truncated is None:
        truncated = torch.zeros_like(terminated)
    else:
        truncated = truncated & ~terminated
    done = terminated | truncated
    n_done = int(done.sum())
    nxt = final
    if n_done:
        nxt = final.clone()
        nxt[done] = reset(n_done) if restart is None else restart(final[done])
    return Transition(nxt, rewards, terminated, truncated, final)


class _ClassicEnv:
    """What the four envs share: parameters, the clock, truncation and auto-reset.

    A subclass sets the class attributes below and implements ``_initial`` (the physical
    part of fresh states from uniforms), ``_dynamics`` (one step of the physics from a dict of
    parameters, floats or per-row ``(B,)`` tensors, the rewards and termination) and
    ``observe``; ``_derived`` adds the quantities derived from the parameters to such a dict.
    It implements ``robust_ac.envs.protocol.Perturbable``.
    """

    name: ClassVar[str]  # the gymnasium id
    gym_class: ClassVar[type[gym.Env]]  # where the spaces come from
    PARAMS: ClassVar[tuple[str, ...]]
    DEFAULTS: ClassVar[dict[str, float]]  # gymnasium's nominal values
    RULES: ClassVar[dict[str, str]]  # name -> _POSITIVE | _NONNEGATIVE
    STATE_DIM: ClassVar[int]  # width of the physical state (without the clock)
    can_terminate: ClassVar[bool]
    obs_dim: ClassVar[int]

    def __init__(self, gamma: float, generator: torch.Generator | None, device: Any,
                 max_episode_steps: int | None, params: dict[str, float],
                 carry_physics: bool = False) -> None:
        self.gamma = float(gamma)
        self.device = torch.device(device)
        self.generator = generator if generator is not None else torch.Generator(self.device)
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"{self.name}: max_episode_steps = {max_episode_steps} is not "
                             "allowed: must be an int >= 1 or None (never truncate)")
        self.max_episode_steps = max_episode_steps
        self.observation_space: gym.Space
        self.action_space: gym.Space
        self.observation_space, self.action_space = self._spaces()
        self.params: dict[str, float] = dict(self.DEFAULTS)
        self._p: dict[str, float] = self._derived(dict(self.params))
        # whether ``reset`` makes rows that carry the env's parameters (else plain rows)
        self.carry_physics = bool(carry_physics)
        self.set_params(**params)

    def _spaces(self) -> tuple[gym.Space, gym.Space]:
        """One copy's observation and action spaces (gymnasium's env's)."""
        spaces_of = self.gym_class()
        return spaces_of.observation_space, spaces_of.action_space

    # ------------------------------------------------------------------ parameters
    def set_params(self, **kw: float) -> None:
        """Set the env's own physical parameters (floats) after checking them. Rows made
        before keep their physics where they carry it (``with_physics``); plain rows are
        stepped with the values current at each step."""
        new = dict(self.params)
        for key, value in kw.items():
            if isinstance(value, Tensor):
                raise ValueError(f"{self.name}: parameter {key!r} is a tensor; the env's "
                                 "parameters are floats (per-copy values travel with the "
                                 "states: with_physics)")
            checked = self._checked(key, value)
            assert isinstance(checked, float)
            new[key] = checked
        self.params = new
        self._p = self._derived(dict(new))
        self._derive()

    # ------------------------------------------------------------------ Perturbable
    @property
    def param_names(self) -> tuple[str, ...]:
        """The physical parameters, in the order a carrying row holds them."""
        return self.PARAMS

    @property
    def nominal_params(self) -> dict[str, float]:
        """Gymnasium's nominal values."""
        return dict(self.DEFAULTS)

    @property
    def state_width(self) -> int:
        """The width of a plain row (physical state and clock)."""
        return self.STATE_DIM + 1

    @property
    def carrying_width(self) -> int:
        """The width of a row that carries its physics."""
        return self.STATE_DIM + len(self.PARAMS) + 1

    def carries(self, states: Tensor) -> bool:
        """Whether ``states`` are rows that carry their physics (``ValueError`` for a width
        that is neither kind's)."""
        width = states.shape[1] if states.dim() == 2 else -1
        if width == self.STATE_DIM + 1:
            return False
        if width == self.STATE_DIM + len(self.PARAMS) + 1:
            return True
        raise ValueError(f"{self.name}: states of shape {tuple(states.shape)}; allowed: "
                         f"(B, {self.STATE_DIM + 1}) (physical state, clock) or "
                         f"(B, {self.STATE_DIM + len(self.PARAMS) + 1}) (physical state, "
                         f"{', '.join(self.PARAMS)}, clock)")

    def with_physics(self, states: Tensor, **params: Param) -> Tensor:
        """``states`` (plain or carrying rows) as rows that carry their physics: the given
        parameters (floats, or per-copy ``(B,)`` tensors), every other one as the row had it
        (a plain row: the env's current value). Checked as ``set_params`` checks."""
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            self._checked(unknown[0], params[unknown[0]])  # raises: unknown parameter
        n = states.shape[0]
        carrying = self.carries(states)
        cols = []
        for i, key in enumerate(self.PARAMS):
            if key in params:
                value = self._checked(key, params[key])
                if isinstance(value, Tensor) and value.shape[0] != n:
                    raise ValueError(f"{self.name}: parameter {key!r} has {value.shape[0]} "
                                     f"values for {n} states")
                col = torch.as_tensor(value, dtype=torch.float64,
                                      device=states.device).expand(n)
            elif carrying:
                col = states[:, self.STATE_DIM + i]
            else:
                col = states.new_full((n,), self.params[key], dtype=torch.float64)
            cols.append(col.to(states.device, torch.float64))
        return torch.cat([states[:, : self.STATE_DIM].to(torch.float64),
                          torch.stack(cols, dim=1), states[:, -1:].to(torch.float64)], dim=1)

    def physics(self, states: Tensor) -> dict[str, Tensor]:
        """Each row's parameters, ``(B,)`` per name (the env's values for plain rows)."""
        if self.carries(states):
            return {k: states[:, self.STATE_DIM + i].clone()
                    for i, k in enumerate(self.PARAMS)}
        return {k: states.new_full((states.shape[0],), v, dtype=torch.float64)
                for k, v in self.params.items()}

    def perturbed(self, **params: float) -> _ClassicEnv:
        """A new env of this class, discount, device, time limit and ``carry_physics`` with
        these parameters (every other one as this env's) and a generator of its own."""
        cls: Any = type(self)
        made: _ClassicEnv = cls(gamma=self.gamma, device=self.device,
                                max_episode_steps=self.max_episode_steps,
                                carry_physics=self.carry_physics,
                                **{**self.params, **params})
        return made

    def _checked(self, key: str, value: Any) -> Param:
        """``value`` as a float or a (B,) float64 tensor on ``self.device``, if allowed."""
        if key not in self.PARAMS:
            raise ValueError(f"{self.name}: unknown parameter {key!r}; allowed: "
                             f"{', '.join(self.PARAMS)}")
        rule = self.RULES[key]
        if isinstance(value, Tensor):
            if value.dim() != 1 or value.shape[0] == 0:
                raise ValueError(f"{self.name}: parameter {key!r} has shape "
                                 f"{tuple(value.shape)}; allowed: a float or a (B,) tensor")
            value = value.to(self.device, torch.float64)
            bad = ~torch.isfinite(value) | (value <= 0 if rule == _POSITIVE else value < 0)
            if bool(bad.any()):
                i = int(bad.nonzero()[0, 0])
                raise ValueError(f"{self.name}: parameter {key!r} = {float(value[i])!r} (copy "
                                 f"{i}) is not allowed: must be {_ALLOWED[rule]}")
            return value
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        ok = math.isfinite(number) and (number > 0 if rule == _POSITIVE else number >= 0)
        if isinstance(value, bool) or not ok:
            raise ValueError(f"{self.name}: parameter {key!r} = {value!r} is not allowed: "
                             f"must be {_ALLOWED[rule]}")
        return number

    def _derive(self) -> None:
        """Keep the attributes derived from ``self.params`` (none by default)."""

    @classmethod
    def _derived(cls, p: dict[str, Any]) -> dict[str, Any]:
        """``p`` (parameters: floats or per-row tensors) with the quantities derived from
        them added (none by default)."""
        return p

    # ------------------------------------------------------------------ protocol
    def _uniform(self, size: int, width: int) -> Tensor:
        """``(size, width)`` float64 uniforms on [0, 1) from ``self.generator``."""
        return torch.rand(size, width, generator=self.generator, dtype=torch.float64,
                          device=self.device)

    def _initial(self, size: int) -> Tensor:
        """The physical part ``(size, STATE_DIM)`` of ``size`` fresh initial states."""
        raise NotImplementedError

    def reset(self, size: int) -> Tensor:
        """``size`` initial states ``s0 ~ ρ`` (gymnasium's distribution), clock 0: plain rows,
        or rows carrying the env's current parameters where ``carry_physics``."""
        phys = self._initial(size)
        if self.carry_physics:
            values = torch.tensor([self.params[k] for k in self.PARAMS], dtype=torch.float64,
                                  device=phys.device)
            return torch.cat([phys, values.expand(size, -1), phys.new_zeros(size, 1)], dim=1)
        return torch.cat([phys, phys.new_zeros(size, 1)], dim=1)

    def _restart(self, rows: Tensor) -> Tensor:
        """Carrying rows whose episode ended, restarted: a fresh physical state ``s0 ~ ρ``
        (the same draws as ``reset``), clock 0, their own parameters kept."""
        out = rows.clone()
        out[:, : self.STATE_DIM] = self._initial(rows.shape[0])
        out[:, -1] = 0.0
        return out

    def _dynamics(self, states: Tensor, actions: Tensor, p: dict[str, Any]
                  ) -> tuple[list[Tensor], Tensor, Tensor]:
        """Gymnasium's step from ``states`` with parameters ``p`` (``_derived``; floats or
        per-row tensors): the successor's physical columns, the rewards (B,) and the
        termination flags (B,)."""
        raise NotImplementedError

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        """One step of every copy; ended episodes (terminated or truncated) restart at a fresh
        ``s0 ~ ρ`` in ``next_states`` (random numbers are drawn for those rows only; a row
        that carries its physics keeps it). Plain rows are stepped with the env's
        parameters, carrying rows each with its own."""
        self._check_actions(states, actions)
        if not self.carries(states):
            columns, rewards, terminated = self._dynamics(states, actions, self._p)
            columns.append(states[:, -1] + 1.0)
            return finish_step(torch.stack(columns, dim=1), rewards, terminated,
                               self.max_episode_steps, self.reset)
        d = self.STATE_DIM
        # one contiguous copy of the parameter columns (elementwise ops on strided columns
        # are slower); the successor is a copy of the rows with the physical columns and the
        # clock replaced (cheaper than concatenating the pieces)
        p = self._derived(dict(zip(self.PARAMS, states[:, d:-1].t().contiguous().unbind(0),
                                   strict=True)))
        columns, rewards, terminated = self._dynamics(states, actions, p)
        final = states.clone()
        final[:, :d] = torch.stack(columns, dim=1)
        final[:, -1] += 1.0
        return finish_step(final, rewards, terminated, self.max_episode_steps, self.reset,
                           restart=self._restart)

    def _check_actions(self, states: Tensor, actions: Tensor) -> None:
        """Raise ValueError unless there is one valid action per state (an index in
        ``range(n)`` for a Discrete space: gymnasium asserts it, and an index out of range
        would silently scale the force here)."""
        if actions.shape[0] != states.shape[0]:
            raise ValueError(f"{self.name}: {actions.shape[0]} actions for "
                             f"{states.shape[0]} states")
        if isinstance(self.action_space, gym.spaces.Discrete):
            n = int(self.action_space.n)
            lo, hi = torch.aminmax(actions) if actions.numel() else (0, 0)
            if actions.dtype.is_floating_point or int(lo) < 0 or int(hi) >= n:
                raise ValueError(f"{self.name}: actions must be integer indices in "
                                 f"0..{n - 1}, got {actions.unique()[:8].tolist()}")

    def observe(self, states: Tensor) -> Tensor:
        """Gymnasium's observation of ``states``, float64 ``(B, obs_dim)``."""
        return states[:, : self.STATE_DIM].clone()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name}, max_episode_steps={self.max_episode_steps})"



class BatchedCartPole(_ClassicEnv):
    """CartPole-v1: gymnasium's ``CartPoleEnv`` (Euler integrator, reward 1 on every step,
    the terminating one included). State ``(x, x_dot, theta, theta_dot, clock)``.

    Parameters: ``length`` (half the pole's length), ``masspole``, ``masscart``,
    ``force_mag``, ``gravity``; ``total_mass`` and ``polemass_length`` are recomputed from
    them (gymnasium computes them once in ``__init__``, so setting ``env.length`` on a
    gymnasium env leaves ``polemass_length`` stale: here they always agree).
    """

    name = "CartPole-v1"
    gym_class = CartPoleEnv
    PARAMS = ("length", "masspole", "masscart", "force_mag", "gravity")
    DEFAULTS: ClassVar[dict[str, float]] = {"length": 0.5, "masspole": 0.1, "masscart": 1.0,
                                            "force_mag": 10.0, "gravity": 9.8}
    RULES: ClassVar[dict[str, str]] = {"length": _POSITIVE, "masspole": _POSITIVE,
                                       "masscart": _POSITIVE, "force_mag": _NONNEGATIVE,
                                       "gravity": _NONNEGATIVE}
    STATE_DIM = 4
    obs_dim = 4
    can_terminate = True
    tau = 0.02
    theta_threshold_radians = 12 * 2 * math.pi / 360
    x_threshold = 2.4

    def __init__(self, gamma: float = 0.99, generator: torch.Generator | None = None,
                 device: Any = "cpu", max_episode_steps: int | None = 500,
                 carry_physics: bool = False, **params: float) -> None:
        super().__init__(gamma, generator, device, max_episode_steps, params, carry_physics)

    @classmethod
    def _derived(cls, p: dict[str, Any]) -> dict[str, Any]:
        p["total_mass"] = p["masspole"] + p["masscart"]
        p["polemass_length"] = p["masspole"] * p["length"]
        return p

    def _derive(self) -> None:
        self.total_mass = self._p["total_mass"]
        self.polemass_length = self._p["polemass_length"]

    def _initial(self, size: int) -> Tensor:
        return -0.05 + (0.05 - -0.05) * self._uniform(size, 4)

    def _dynamics(self, states: Tensor, actions: Tensor, p: dict[str, Any]
                  ) -> tuple[list[Tensor], Tensor, Tensor]:
        tau = self.tau
        total_mass, polemass_length = p["total_mass"], p["polemass_length"]
        x, x_dot, theta, theta_dot = states[:, :4].unbind(1)
        force = (actions * 2 - 1).to(torch.float64) * p["force_mag"]  # ±force_mag, exact
        costheta = torch.cos(theta)
        sintheta = torch.sin(theta)
        temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass
        thetaacc = (p["gravity"] * sintheta - costheta * temp) / (
            p["length"] * (4.0 / 3.0 - p["masspole"] * (costheta * costheta) / total_mass))
        xacc = temp - polemass_length * thetaacc * costheta / total_mass
        x = x + tau * x_dot
        x_dot = x_dot + tau * xacc
        theta = theta + tau * theta_dot
        theta_dot = theta_dot + tau * thetaacc
        terminated = (x.abs() > self.x_threshold) | (theta.abs() > self.theta_threshold_radians)
        rewards = torch.ones_like(x)
        return [x, x_dot, theta, theta_dot], rewards, terminated


def _wrap(x: Tensor, m: float, M: float) -> Tensor:
    """Gymnasium's acrobot ``wrap``: add or subtract ``M - m`` until ``m <= x <= M`` (the same
    repeated subtraction, so the same rounding; infinities are left alone, where gymnasium
    would loop forever)."""
    diff = M - m
    finite = torch.isfinite(x)
    while bool((over := (x > M) & finite).any()):
        x = torch.where(over, x - diff, x)
    while bool((under := (x < m) & finite).any()):
        x = torch.where(under, x + diff, x)
    return x


class BatchedAcrobot(_ClassicEnv):
    """Acrobot-v1: gymnasium's ``AcrobotEnv`` ("book" dynamics, one rk4 step of dt = 0.2,
    angles wrapped to [-π, π], velocities bounded, no torque noise, reward -1 per step and 0
    on the terminating one). State ``(theta1, theta2, dtheta1, dtheta2, clock)``.

    Parameters: ``link_length_1``, ``link_length_2``, ``link_mass_1``, ``link_mass_2``.
    Gymnasium fixes the centres of mass at ``LINK_COM_POS = 0.5`` and both moments of inertia
    at ``LINK_MOI = 1`` whatever the lengths (its ``LINK_LENGTH_2`` is used only to render).
    Here what follows from the links scales with them: the centre of mass of link i is at
    ``l_i / 2`` and its moment of inertia is ``LINK_MOI · m_i · l_i²`` (kg, m: the rigid-body
    scaling), and the episode ends when the tip rises above the fixed line at height 1
    (``-l1 cos θ1 - l2 cos(θ1 + θ2) > 1``). At the nominal values (all 1) every formula is
    gymnasium's, operation for operation.
    """

    name = "Acrobot-v1"
    gym_class = AcrobotEnv
    PARAMS = ("link_length_1", "link_length_2", "link_mass_1", "link_mass_2")
    DEFAULTS: ClassVar[dict[str, float]] = {"link_length_1": 1.0, "link_length_2": 1.0,
                                            "link_mass_1": 1.0, "link_mass_2": 1.0}
    RULES: ClassVar[dict[str, str]] = dict.fromkeys(PARAMS, _POSITIVE)
    STATE_DIM = 4
    obs_dim = 6
    can_terminate = True
    dt = 0.2
    g = 9.8
    LINK_MOI = 1.0
    MAX_VEL_1 = 4 * math.pi
    MAX_VEL_2 = 9 * math.pi

    def __init__(self, gamma: float = 0.99, generator: torch.Generator | None = None,
                 device: Any = "cpu", max_episode_steps: int | None = 500,
                 carry_physics: bool = False, **params: float) -> None:
        super().__init__(gamma, generator, device, max_episode_steps, params, carry_physics)

    @classmethod
    def _derived(cls, p: dict[str, Any]) -> dict[str, Any]:
        p["lc1"] = p["link_length_1"] / 2  # 0.5 at the nominal length
        p["lc2"] = p["link_length_2"] / 2
        p["I1"] = cls.LINK_MOI * p["link_mass_1"] * p["link_length_1"] ** 2  # 1.0 nominal
        p["I2"] = cls.LINK_MOI * p["link_mass_2"] * p["link_length_2"] ** 2
        return p

    def _derive(self) -> None:
        self.lc1, self.lc2 = self._p["lc1"], self._p["lc2"]
        self.I1, self.I2 = self._p["I1"], self._p["I2"]

    def _initial(self, size: int) -> Tensor:
        # gymnasium casts Acrobot's initial state to float32: the same support here
        s = -0.1 + (0.1 - -0.1) * self._uniform(size, 4)
        return s.to(torch.float32).to(torch.float64)

    def _dsdt(self, theta1: Tensor, theta2: Tensor, dtheta1: Tensor, dtheta2: Tensor,
              a: Tensor, p: dict[str, Any]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Gymnasium's ``_dsdt`` ("book" branch): the time derivative of the state."""
        pi, g = math.pi, self.g
        m1, m2, l1 = p["link_mass_1"], p["link_mass_2"], p["link_length_1"]
        lc1, lc2, I1, I2 = p["lc1"], p["lc2"], p["I1"], p["I2"]
        cos2, sin2 = torch.cos(theta2), torch.sin(theta2)
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * cos2) + I1 + I2
        d2 = m2 * (lc2**2 + l1 * lc2 * cos2) + I2
        phi2 = m2 * lc2 * g * torch.cos(theta1 + theta2 - pi / 2.0)
        phi1 = (
            -m2 * l1 * lc2 * (dtheta2 * dtheta2) * sin2
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin2
            + (m1 * lc1 + m2 * l1) * g * torch.cos(theta1 - pi / 2)
            + phi2
        )
        ddtheta2 = (
            a + d2 / d1 * phi1 - m2 * l1 * lc2 * (dtheta1 * dtheta1) * sin2 - phi2
        ) / (m2 * lc2**2 + I2 - (d2 * d2) / d1)
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return dtheta1, dtheta2, ddtheta1, ddtheta2

    def _dynamics(self, states: Tensor, actions: Tensor, p: dict[str, Any]
                  ) -> tuple[list[Tensor], Tensor, Tensor]:
        y0 = list(states[:, :4].unbind(1))
        torque = actions.to(torch.float64) - 1.0  # AVAIL_TORQUE = [-1, 0, 1]
        dt = self.dt
        dt2 = dt / 2.0

        def f(ys: list[Tensor]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
            return self._dsdt(ys[0], ys[1], ys[2], ys[3], torque, p)

        k1 = f(y0)
        k2 = f([y + dt2 * k for y, k in zip(y0, k1, strict=True)])
        k3 = f([y + dt2 * k for y, k in zip(y0, k2, strict=True)])
        k4 = f([y + dt * k for y, k in zip(y0, k3, strict=True)])
        ns = [y + dt / 6.0 * (a + 2 * b + 2 * c + d)
              for y, a, b, c, d in zip(y0, k1, k2, k3, k4, strict=True)]
        ns[0] = _wrap(ns[0], -math.pi, math.pi)
        ns[1] = _wrap(ns[1], -math.pi, math.pi)
        ns[2] = ns[2].clamp(-self.MAX_VEL_1, self.MAX_VEL_1)
        ns[3] = ns[3].clamp(-self.MAX_VEL_2, self.MAX_VEL_2)
        height = (-p["link_length_1"] * torch.cos(ns[0])
                  - p["link_length_2"] * torch.cos(ns[1] + ns[0]))
        terminated = height > 1.0
        rewards = terminated.to(torch.float64) - 1.0
        return ns, rewards, terminated

    def observe(self, states: Tensor) -> Tensor:
        """``(cos θ1, sin θ1, cos θ2, sin θ2, θ1dot, θ2dot)``, float64 ``(B, 6)``."""
        t1, t2, d1, d2 = states[:, :4].unbind(1)
        return torch.stack([torch.cos(t1), torch.sin(t1), torch.cos(t2), torch.sin(t2),
                            d1, d2], dim=1)


class BatchedMountainCar(_ClassicEnv):
    """MountainCar-v0: gymnasium's ``MountainCarEnv`` (goal velocity 0, reward -1 per step).
    State ``(position, velocity, clock)``. Parameters: ``force``, ``gravity``."""

    name = "MountainCar-v0"
    gym_class = MountainCarEnv
    PARAMS = ("force", "gravity")
    DEFAULTS: ClassVar[dict[str, float]] = {"force": 0.001, "gravity": 0.0025}
    RULES: ClassVar[dict[str, str]] = dict.fromkeys(PARAMS, _NONNEGATIVE)
    STATE_DIM = 2
    obs_dim = 2
    can_terminate = True
    min_position = -1.2
    max_position = 0.6
    max_speed = 0.07
    goal_position = 0.5
    goal_velocity = 0.0

    def __init__(self, gamma: float = 0.99, generator: torch.Generator | None = None,
                 device: Any = "cpu", max_episode_steps: int | None = 200,
                 carry_physics: bool = False, **params: float) -> None:
        super().__init__(gamma, generator, device, max_episode_steps, params, carry_physics)

    def _initial(self, size: int) -> Tensor:
        position = -0.6 + (-0.4 - -0.6) * self._uniform(size, 1)
        return torch.cat([position, torch.zeros_like(position)], dim=1)

    def _dynamics(self, states: Tensor, actions: Tensor, p: dict[str, Any]
                  ) -> tuple[list[Tensor], Tensor, Tensor]:
        position, velocity = states[:, :2].unbind(1)
        push = (actions - 1).to(torch.float64) * p["force"]
        velocity = velocity + (push + torch.cos(3 * position) * (-p["gravity"]))
        velocity = velocity.clamp(-self.max_speed, self.max_speed)
        position = (position + velocity).clamp(self.min_position, self.max_position)
        velocity = torch.where((position == self.min_position) & (velocity < 0),
                               torch.zeros_like(velocity), velocity)
        terminated = (position >= self.goal_position) & (velocity >= self.goal_velocity)
        rewards = torch.full_like(position, -1.0)
        return [position, velocity], rewards, terminated


def angle_normalize(x: Tensor) -> Tensor:
    """Gymnasium's pendulum ``angle_normalize``: ``x`` mapped to [-π, π)."""
    return torch.remainder(x + math.pi, 2 * math.pi) - math.pi


class BatchedPendulum(_ClassicEnv):
    """Pendulum-v1: gymnasium's ``PendulumEnv`` (never terminates; reward
    ``-(angle_normalize(θ)² + 0.1 θdot² + 0.001 u²)`` with the torque ``u`` clipped to
    [-2, 2]). State ``(theta, theta_dot, clock)`` (θ is not normalised, as in gymnasium).
    Actions: float64 ``(B, 1)`` torques. Parameters: ``m``, ``l``, ``g``."""

    name = "Pendulum-v1"
    gym_class = PendulumEnv
    PARAMS = ("m", "l", "g")
    DEFAULTS: ClassVar[dict[str, float]] = {"m": 1.0, "l": 1.0, "g": 10.0}
    RULES: ClassVar[dict[str, str]] = {"m": _POSITIVE, "l": _POSITIVE, "g": _NONNEGATIVE}
    STATE_DIM = 2
    obs_dim = 3
    can_terminate = False
    max_speed = 8.0
    max_torque = 2.0
    dt = 0.05

    def __init__(self, gamma: float = 0.99, generator: torch.Generator | None = None,
                 device: Any = "cpu", max_episode_steps: int | None = 200,
                 carry_physics: bool = False, **params: float) -> None:
        super().__init__(gamma, generator, device, max_episode_steps, params, carry_physics)

    def _initial(self, size: int) -> Tensor:
        high = torch.tensor([np.pi, 1.0], dtype=torch.float64, device=self.device)
        return -high + (high - -high) * self._uniform(size, 2)

    def _dynamics(self, states: Tensor, actions: Tensor, p: dict[str, Any]
                  ) -> tuple[list[Tensor], Tensor, Tensor]:
        dt = self.dt
        g, m, length = p["g"], p["m"], p["l"]
        th, thdot = states[:, :2].unbind(1)
        u = actions.to(torch.float64).reshape(th.shape[0], -1)[:, 0]
        u = u.clamp(-self.max_torque, self.max_torque)
        costs = angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
        newthdot = thdot + (3 * g / (2 * length) * torch.sin(th) + 3.0 / (m * length**2) * u) * dt
        newthdot = newthdot.clamp(-self.max_speed, self.max_speed)
        newth = th + newthdot * dt
        terminated = torch.zeros_like(th, dtype=torch.bool)
        return [newth, newthdot], -costs, terminated

    def observe(self, states: Tensor) -> Tensor:
        """``(cos θ, sin θ, θdot)``, float64 ``(B, 3)``."""
        th, thdot = states[:, :2].unbind(1)
        return torch.stack([torch.cos(th), torch.sin(th), thdot], dim=1)


CLASSIC: dict[str, type[_ClassicEnv]] = {
    cls.name: cls for cls in (BatchedCartPole, BatchedAcrobot, BatchedMountainCar,
                              BatchedPendulum)
}

ClassicEnv = _ClassicEnv  # the public name of the shared base class

__all__ = [
    "CLASSIC",
    "BatchedAcrobot",
    "BatchedCartPole",
    "BatchedMountainCar",
    "BatchedPendulum",
    "ClassicEnv",
    "angle_normalize",
    "finish_step",
]
