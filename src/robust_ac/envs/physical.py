"""The base class of every physical env (classic control and MuJoCo) and what they share.

``PhysicalEnv`` steps many copies of one env at once; a state is a float64 row holding the
physical state and, last, the number of steps elapsed in the episode (docs/method.md §5).
``finish_step`` does the bookkeeping of a step (truncation at the time limit, the fresh start
of ended episodes); ``POSITIVE`` and ``NONNEGATIVE`` are the rules a parameter's values follow.

Physical parameters (perturbation studies). The env's own values are floats, set at
construction or with ``set_params``; a plain row ``(physical state, clock)`` is stepped with
them. A row may also carry its own physics: ``(physical state, parameters in PARAMS order,
clock)``, made by ``with_physics`` (or by ``reset`` where the env was built with
``carry_physics=True``). Such a row keeps its parameters wherever it goes (a batch that
shrinks, is re-ordered or concatenated, a stored state put back later, the fresh start of a
copy whose episode ended), so nothing is matched to copies by position. At the env's values a
plain row and a carrying row step to the same physical state, bit for bit. Every value must
be finite; a ``POSITIVE`` one (masses, lengths) > 0, a ``NONNEGATIVE`` one (gravity, force
magnitudes) >= 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import torch
from torch import Tensor

from robust_ac.envs.protocol import Transition

Param = float | Tensor

POSITIVE = "positive"
NONNEGATIVE = "nonnegative"
ALLOWED = {POSITIVE: "a finite number > 0", NONNEGATIVE: "a finite number >= 0"}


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


class PhysicalEnv:
    """What every physical env shares: parameters, the clock, truncation and auto-reset.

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
    RULES: ClassVar[dict[str, str]]  # name -> POSITIVE | NONNEGATIVE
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

    def perturbed(self, **params: float) -> PhysicalEnv:
        """A new env of this class, discount, device, time limit and ``carry_physics`` with
        these parameters (every other one as this env's) and a generator of its own."""
        cls: Any = type(self)
        made: PhysicalEnv = cls(gamma=self.gamma, device=self.device,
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
            bad = ~torch.isfinite(value) | (value <= 0 if rule == POSITIVE else value < 0)
            if bool(bad.any()):
                i = int(bad.nonzero()[0, 0])
                raise ValueError(f"{self.name}: parameter {key!r} = {float(value[i])!r} (copy "
                                 f"{i}) is not allowed: must be {ALLOWED[rule]}")
            return value
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        ok = math.isfinite(number) and (number > 0 if rule == POSITIVE else number >= 0)
        if isinstance(value, bool) or not ok:
            raise ValueError(f"{self.name}: parameter {key!r} = {value!r} is not allowed: "
                             f"must be {ALLOWED[rule]}")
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


__all__ = ["ALLOWED", "NONNEGATIVE", "POSITIVE", "Param", "PhysicalEnv", "finish_step"]
