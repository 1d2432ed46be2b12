"""Policies under perturbed physics: return and worst-case J over a grid of parameter values.

For any ``Perturbable`` env (``robust_ac.envs.protocol``) and a grid over one of its physical
parameters, or the product grid of two, each grid point gets

* the undiscounted nominal return over ``episodes`` episodes (mean and standard deviation),
  of the greedy (arg-max, a Gaussian policy's clipped mean) and/or the sampled policy:
  ``grid_returns``, ONE batch of ``points × episodes`` copies whose rows carry their own
  physics (``Perturbable.with_physics``), so ended copies simply leave the batch. Every point
  starts from the same ``episodes`` initial states (common random numbers: the differences
  along the grid are the physics', not the start states'), the first draw of a generator
  seeded with ``seed``, exactly as ``monte_carlo.nominal_returns`` draws them: at a single
  point the returns are ``nominal_returns`` on the env with that point's parameters, episode
  for episode (greedy and sampled; with several points the sampled policy's action draws
  are batched differently, so they agree within Monte-Carlo error only);
* the worst-case J under R-contamination, by the Monte-Carlo evaluator
  (``monte_carlo.mc_worst_case``, the estimate ``MonteCarloEvaluator`` logs as
  ``robust/worst_case_J``, with its bootstrap interval) run on an env whose own parameters
  are the point's (``Perturbable.perturbed``), for the sampled policy π, from a generator
  seeded with ``seed`` at every point (common random numbers again). At the env's own values
  it is the number ``MonteCarloEvaluator(env, R, ..., seed)`` gives.

Grids from ``linspace`` include both ends of their range.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from torch import Tensor, nn

from robust_ac.actions import FrozenPolicy
from robust_ac.envs.protocol import Perturbable
from robust_ac.evaluation.monte_carlo import MCResult, env_generator, mc_worst_case

Act = Callable[[Tensor], Tensor]  # states (B, ...) -> actions (B, ...)
MODES = ("greedy", "sampled")


class Progress(Protocol):
    """Where the evaluation reports how far it is (the command line's progress bar): a stage
    begins with ``start`` (what it does, how many units, the unit's name), ``update`` adds
    units done (``live``: the copies still running, where the stage has copies), ``finish``
    ends the stage."""

    def start(self, desc: str, total: int, unit: str) -> None: ...

    def update(self, n: int = 1, live: int | None = None) -> None: ...

    def finish(self) -> None: ...


def linspace(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, both ends included (numpy's
    ``linspace``; ``arange`` would silently drop the upper bound)."""
    if isinstance(num, bool) or not isinstance(num, int) or num < 2:
        raise ValueError(f"linspace num={num!r}; allowed: an int >= 2")
    return [float(v) for v in np.linspace(float(start), float(stop), num)]


@dataclass(frozen=True)
class Grid:
    """A grid over one parameter, or the product grid of two: ``axes`` maps each name to its
    absolute values. ``points`` lists the product, the last name varying fastest."""

    axes: Mapping[str, tuple[float, ...]]

    def __post_init__(self) -> None:
        if not 1 <= len(self.axes) <= 2:
            raise ValueError(f"a grid is over one or two parameters, got {list(self.axes)}")
        for name, values in self.axes.items():
            if len(values) == 0:
                raise ValueError(f"the grid's parameter {name!r} has no values")

    @classmethod
    def of(cls, **axes: Sequence[float]) -> Grid:
        """``Grid.of(length=[...])`` or ``Grid.of(length=[...], masspole=[...])``."""
        return cls({k: tuple(float(v) for v in vs) for k, vs in axes.items()})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values())

    @property
    def points(self) -> list[dict[str, float]]:
        return [dict(zip(self.names, combo, strict=True))
                for combo in itertools.product(*self.axes.values())]


def check_grid(env: Perturbable, grid: Grid) -> None:
    """``ValueError`` (one line, the env's message) unless every name is a parameter of
    ``env`` and every value is allowed."""
    for name in grid.names:
        if name not in env.param_names:
            raise ValueError(f"{name!r} is not a parameter of the env; allowed: "
                             f"{', '.join(env.param_names)}")
    for name, values in grid.axes.items():
        for v in values:  # validation only: the simulation is batched over points
            env.perturbed(**{name: v})


def grid_returns(env: Perturbable, act: Act, points: Sequence[Mapping[str, float]],
                 episodes: int, max_steps: int, generator: torch.Generator,
                 progress: Progress | None = None) -> Tensor:
    """The undiscounted return ``(len(points), episodes)`` of one episode per copy at each
    point (a dict of parameter values; every other parameter as ``env``'s).

    One batch of copies (copy ``v · episodes + e``) whose rows carry their physics; every
    point starts from the same ``episodes`` initial states, the first draw from
    ``generator`` (as ``nominal_returns``). An episode ends at its first terminated or
    truncated step or after ``max_steps`` steps, and its copy leaves the batch. ``act`` maps
    states to actions and draws its randomness, if any, from ``generator``; the env's
    generator is swapped for ``generator`` during the call (``env`` is not modified).
    ``progress``: ``len(points) · episodes · max_steps`` copy-steps in all; each time step
    adds one per live copy, and a copy that ends adds the steps it will not take.
    """
    if len(points) == 0 or episodes < 1 or max_steps < 1:
        raise ValueError("grid_returns needs at least one point, episodes >= 1 and "
                         f"max_steps >= 1 (got {len(points)}, {episodes}, {max_steps})")
    with env_generator(env, generator):
        start = env.reset(episodes)
        states = torch.cat([env.with_physics(start, **dict(p)) for p in points])
        n = states.shape[0]
        ret = torch.zeros(n, dtype=torch.float64, device=states.device)
        live = torch.arange(n, device=states.device)
        if progress is not None:
            progress.start(f"returns, {len(points)} point(s) x {episodes} episodes",
                           n * max_steps, "copy-step")
        for t in range(1, max_steps + 1):
            tr = env.step(states, act(states))
            ret.index_add_(0, live, tr.rewards.to(torch.float64))
            keep = ~(tr.terminated | tr.truncated)
            if progress is not None:  # an ended copy's remaining steps are done too
                ended = int(live.numel() - int(keep.sum()))
                progress.update(int(live.numel()) + ended * (max_steps - t),
                                live=int(live.numel()) - ended)
            states, live = tr.next_states[keep], live[keep]
            if live.numel() == 0:
                break
        if progress is not None:
            progress.finish()
    return ret.reshape(len(points), episodes)


@dataclass(frozen=True)
class WorstCaseSettings:
    """The Monte-Carlo evaluator's settings (``mc_worst_case``; a run's ``eval.*``)."""

    starts: int = 256
    rollouts: int = 16
    candidates: int = 256
    max_steps: int = 2000
    level: float = 0.95
    tail: float = 1e-6
    bootstrap: int = 1000


def grid_worst_case(env: Perturbable, make_act: Callable[[Perturbable, torch.Generator], Act],
                    R: float, points: Sequence[Mapping[str, float]],
                    settings: WorstCaseSettings, seed: int,
                    candidates: Tensor | None = None,
                    progress: Progress | None = None) -> list[MCResult]:
    """``mc_worst_case`` at each point: on ``env.perturbed(**point)``, with a generator
    seeded with ``seed`` and the actions ``make_act(that env, that generator)``.
    ``candidates``: extra plain state rows for nature (each takes every point's physics).
    ``progress``: one unit per point."""
    out = []
    if progress is not None:
        progress.start(f"worst-case J at R = {R:g}", len(points), "point")
    for p in points:
        at = env.perturbed(**dict(p))
        gen = torch.Generator(at.device).manual_seed(int(seed))
        out.append(mc_worst_case(at, make_act(at, gen), R, starts=settings.starts,
                                 rollouts=settings.rollouts, candidates=candidates,
                                 sampled_candidates=settings.candidates,
                                 max_steps=settings.max_steps, level=settings.level,
                                 generator=gen, bootstrap=settings.bootstrap,
                                 tail=settings.tail))
        if progress is not None:
            progress.update(1)
    if progress is not None:
        progress.finish()
    return out


def policy_act(policy: nn.Module, env: Perturbable, mode: str,
               generator: torch.Generator) -> Act:
    """States -> actions of a ``robust_ac.policies`` module: the most likely action (a
    Gaussian policy's clipped mean) for ``greedy``, a draw from π (from ``generator``) for
    ``sampled``."""
    frozen = FrozenPolicy(policy, env)  # type: ignore[arg-type]
    if mode == "greedy":
        return frozen.greedy
    if mode == "sampled":
        return lambda states: frozen.sample(states, generator)
    raise ValueError(f"mode {mode!r}; allowed: {', '.join(MODES)}")


@dataclass
class GridResult:
    """Per grid point (``grid.points`` order): the returns ``(points, episodes)`` of each
    policy mode, and, where computed, the worst-case J at radius ``R`` with its interval."""

    grid: Grid
    returns: dict[str, np.ndarray]
    R: float | None = None
    worst_case: list[MCResult] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def points(self) -> list[dict[str, float]]:
        return self.grid.points

    def mean(self, mode: str = "greedy") -> np.ndarray:
        return self.returns[mode].mean(1)

    def std(self, mode: str = "greedy") -> np.ndarray:
        """The standard deviation over episodes (ddof 1; nan for one episode)."""
        r = self.returns[mode]
        return r.std(1, ddof=1) if r.shape[1] > 1 else np.full(r.shape[0], math.nan)

    def _mc(self, key: str) -> np.ndarray:
        if self.worst_case is None:
            return np.full(len(self.points), math.nan)
        return np.array([getattr(res, key) for res in self.worst_case], dtype=np.float64)

    @property
    def J(self) -> np.ndarray:
        return self._mc("J")

    @property
    def J_low(self) -> np.ndarray:
        return self._mc("ci_low")

    @property
    def J_high(self) -> np.ndarray:
        return self._mc("ci_high")

    def rows(self) -> list[dict[str, float]]:
        """One dict per point: the parameter values, ``<mode>_mean``, ``<mode>_std`` and,
        where computed, ``worst_case_J``, ``worst_case_J_low``, ``worst_case_J_high``."""
        out = []
        for i, p in enumerate(self.points):
            row: dict[str, float] = dict(p)
            for mode in self.returns:
                row[f"{mode}_mean"] = float(self.mean(mode)[i])
                row[f"{mode}_std"] = float(self.std(mode)[i])
            if self.worst_case is not None:
                row["worst_case_J"] = float(self.J[i])
                row["worst_case_J_low"] = float(self.J_low[i])
                row["worst_case_J_high"] = float(self.J_high[i])
            out.append(row)
        return out


    def summary(self, mode: str = "greedy") -> dict[str, Any]:
        """The grid's average and worst case (M2TD3's protocol): the mean over points of each
        point's mean return, the lowest point's mean return and that point; with the
        worst-case J, its average and lowest value over the points too."""
        means = self.mean(mode)
        worst = int(np.argmin(means))
        out: dict[str, Any] = {"mode": mode, "points": len(self.points),
                               "average": float(means.mean()), "worst": float(means[worst]),
                               "worst_point": dict(self.points[worst])}
        if self.worst_case is not None:
            out["worst_case_J_average"] = float(self.J.mean())
            out["worst_case_J_worst"] = float(self.J.min())
        return out

    def table(self, mode: str = "greedy") -> np.ndarray:
        """The mean returns as an array of ``grid.shape`` (first name: rows)."""
        return self.mean(mode).reshape(self.grid.shape)


def evaluate_grid(env: Perturbable, policy: nn.Module, grid: Grid, *, episodes: int = 100,
                  max_steps: int | None = None, modes: Sequence[str] = ("greedy",),
                  R: float | None = None, worst_case: WorstCaseSettings | None = None,
                  seed: int = 0, candidates: Tensor | None = None,
                  progress: Progress | None = None) -> GridResult:
    """A policy over ``grid``: the returns of each of ``modes`` (``grid_returns``, each mode
    from its own generator seeded with ``seed``) and, given ``R`` and ``worst_case``, the
    worst-case J of the sampled policy at each point (``grid_worst_case``).

    ``max_steps`` caps the nominal episodes (default: the env's time limit, else
    ``worst_case.max_steps``, else 2000). ``progress`` hears of every stage (``Progress``).
    """
    check_grid(env, grid)
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise ValueError(f"modes {list(modes)!r}; allowed: one or both of {', '.join(MODES)}")
    if (R is None) != (worst_case is None):
        raise ValueError("the worst-case J needs both R and worst_case settings")
    limit = getattr(env, "max_episode_steps", None)
    steps = int(max_steps if max_steps is not None else limit if limit is not None
                else worst_case.max_steps if worst_case is not None else 2000)
    points = grid.points
    returns = {}
    for mode in modes:
        gen = torch.Generator(env.device).manual_seed(int(seed))
        act = policy_act(policy, env, mode, gen)
        returns[mode] = grid_returns(env, act, points, episodes, steps, gen,
                                     progress).cpu().numpy()
    mc = None
    if R is not None and worst_case is not None:
        mc = grid_worst_case(env, lambda e, g: policy_act(policy, e, "sampled", g), R, points,
                             worst_case, seed, candidates, progress)
    return GridResult(grid, returns, R, mc)


__all__ = ["MODES", "Grid", "GridResult", "Progress", "WorstCaseSettings", "check_grid",
           "evaluate_grid", "grid_returns", "grid_worst_case", "linspace", "policy_act"]
