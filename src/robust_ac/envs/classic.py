"""Batched classic-control environments in torch: CartPole, Acrobot, MountainCar, Pendulum.

Each class steps many copies of one gymnasium classic-control env at once with float64 tensor
ops and reproduces gymnasium's dynamics, rewards, termination rules and initial distribution
(``gymnasium.envs.classic_control``, v1.x): the same formulas in the same order of operations,
so results agree with gymnasium's to rounding (its ``sin``/``cos`` are numpy's, ours torch's;
the arithmetic is otherwise identical). A state is a float64 row holding gymnasium's
``unwrapped.state`` and, last, the number of steps elapsed in the episode (docs/method.md §5).

Physical parameters (perturbation studies): as every physical env's (the base class
``robust_ac.envs.physical.PhysicalEnv``: the env's own values, or rows that carry their
physics). The rule for allowed values: every value must be finite; masses and lengths must be
> 0 (the dynamics divide by them, or a non-positive one has no physical meaning); gravity and
force magnitudes must be >= 0 (0 means none; a negative one would reverse the physics rather
than perturb it).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium.envs.classic_control.acrobot import AcrobotEnv
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv
from gymnasium.envs.classic_control.pendulum import PendulumEnv
from torch import Tensor

from robust_ac.envs.physical import NONNEGATIVE, POSITIVE, PhysicalEnv, finish_step


class BatchedCartPole(PhysicalEnv):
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
    RULES: ClassVar[dict[str, str]] = {"length": POSITIVE, "masspole": POSITIVE,
                                       "masscart": POSITIVE, "force_mag": NONNEGATIVE,
                                       "gravity": NONNEGATIVE}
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


class BatchedAcrobot(PhysicalEnv):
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
    RULES: ClassVar[dict[str, str]] = dict.fromkeys(PARAMS, POSITIVE)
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


class BatchedMountainCar(PhysicalEnv):
    """MountainCar-v0: gymnasium's ``MountainCarEnv`` (goal velocity 0, reward -1 per step).
    State ``(position, velocity, clock)``. Parameters: ``force``, ``gravity``."""

    name = "MountainCar-v0"
    gym_class = MountainCarEnv
    PARAMS = ("force", "gravity")
    DEFAULTS: ClassVar[dict[str, float]] = {"force": 0.001, "gravity": 0.0025}
    RULES: ClassVar[dict[str, str]] = dict.fromkeys(PARAMS, NONNEGATIVE)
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


class BatchedPendulum(PhysicalEnv):
    """Pendulum-v1: gymnasium's ``PendulumEnv`` (never terminates; reward
    ``-(angle_normalize(θ)² + 0.1 θdot² + 0.001 u²)`` with the torque ``u`` clipped to
    [-2, 2]). State ``(theta, theta_dot, clock)`` (θ is not normalised, as in gymnasium).
    Actions: float64 ``(B, 1)`` torques. Parameters: ``m``, ``l``, ``g``."""

    name = "Pendulum-v1"
    gym_class = PendulumEnv
    PARAMS = ("m", "l", "g")
    DEFAULTS: ClassVar[dict[str, float]] = {"m": 1.0, "l": 1.0, "g": 10.0}
    RULES: ClassVar[dict[str, str]] = {"m": POSITIVE, "l": POSITIVE, "g": NONNEGATIVE}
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


CLASSIC: dict[str, type[PhysicalEnv]] = {
    cls.name: cls for cls in (BatchedCartPole, BatchedAcrobot, BatchedMountainCar,
                              BatchedPendulum)
}

ClassicEnv = PhysicalEnv  # the base class under its earlier name (robust_ac.envs.physical)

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
