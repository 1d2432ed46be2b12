"""Return and worst-case J under perturbed physics: ``python -m robust_ac.perturb run=<dir> ...``.

The robustness protocol of the deep robust-RL literature: a saved policy's undiscounted
return as one physical parameter of its env moves away from the value it was trained at, and
beside it the worst-case J under R-contamination at each value. Any env with physical
parameters (a ``robust_ac.envs.protocol.Perturbable`` env: the batched classic-control envs,
``robust_ac.envs.classic`` ``PARAMS``) works. For each run dir, the env is rebuilt from the
run's ``config.yaml`` (``env.*``), the policy is ``policy.pt`` (``robust_ac.load_policy``),
and the grid is evaluated by ``robust_ac.evaluation.perturbed``: ``episodes`` episodes at
each of the ``V`` values run as ONE batch of ``V × episodes`` copies whose state rows carry
their own physics (one Python loop over time steps, none over copies or values); the
worst-case J at each value is the Monte-Carlo evaluator's (``mc_worst_case``, with the
run's ``eval.*`` settings and its R unless ``R=`` is given) on an env with that value.

Every value gets the same ``episodes`` initial states (common random numbers: the curve's
differences are the physics', not the start states'), drawn first from a generator seeded
with ``seed``, exactly as ``nominal_returns`` draws them. So with ``deterministic=true`` (the
greedy, arg-max action: the default) the returns at the nominal value are those of
``nominal_returns`` on the unperturbed env with the same seed, episode for episode; with
``deterministic=false`` (actions sampled from π) they agree within Monte-Carlo error only
(the action draws are batched differently). The worst-case J (of the sampled policy π) at the
run's own value is the ``robust/worst_case_J`` that ``MonteCarloEvaluator`` gives with the
same seed and settings.

Keys (Hydra override syntax, as ``train.py``)::

    run=<dir> | run=[dirA,dirB,...]   run dirs holding config.yaml and policy.pt (required)
    param=<name>                      one of the env's parameters (e.g. length for CartPole)
    values=[v1,v2,...]                the values; or linspace=[start,stop,num] (both ends)
    grid=<name>                       a file of configs/perturb/ (param, scale, linspace; or
                                      params: {a: [start,stop,num], b: [...]}, a 2-D grid)
    scale=false                       false: values are absolute (the default without grid=);
                                      true: factors of the run's own value (the grids' choice)
    episodes=100  seed=0  deterministic=true
    max_steps=null                    null: the env's time limit (CartPole 500, Pendulum 200)
    worst_case=true                   false: the returns alone (no Monte-Carlo worst-case J)
    R=null                            the radius of the worst-case J; null: each run's R
    out=.                             where the combined outputs of several runs go
    plot=true  threads=1

A 2-D grid (``params:`` in the grid file, e.g. ``hopper_friction_mass``: M2TD3's world
friction × torso mass) writes into each run dir ``perturb_<a>_<b>.csv`` (one row per point:
both values, the mean and std of the return, the worst-case J where computed),
``perturb_<a>_<b>.json`` (the points, and the grid's average and worst case: the mean over
points of each point's mean return, the lowest one and where) and ``perturb_<a>_<b>.png``
(heat maps), and prints the table.

Writes into each run dir ``perturb_<param>.csv`` (columns value, mean, std, episodes, factor:
the absolute value, the mean and standard deviation of the return over the episodes, their
number, and the value over the run's own value; then R, worst_case_J, worst_case_J_low,
worst_case_J_high where computed), ``perturb_<param>.json`` (the same, with the run's method)
and ``perturb_<param>.png`` (mean ± one std; the worst-case J and its interval beside it).
Given several run dirs, also ``perturb_<param>.csv`` / ``.json`` / ``.png`` in ``out``: the
runs grouped by method (``algo.name`` and ``algo.train_R`` of each run's config.yaml; seeds
differ within a method), per method the median over its runs of each run's mean return (and
worst-case J) with the 5-95 % band, one curve per method with a legend. Every check (keys,
values, run dirs, envs, policies) is made before anything is simulated or written; a failure
is one line on stderr and exit status 2 (``HYDRA_FULL_ERROR=1`` for the traceback).

    python -m robust_ac.perturb run=outputs/.../run param=length values=[0.25,0.5,1.0]
    python -m robust_ac.perturb run=[runs/s0,runs/s1,runs/s2] grid=cartpole_length out=plots
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from torch import Tensor

from robust_ac.config import ConfigError
from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.protocol import Perturbable, obs_dim
from robust_ac.evaluation import perturbed
from robust_ac.uncertainty import RContamination

Act = Callable[[Tensor], Tensor]  # states (B, ...) -> actions (B, ...)

PROG = "robust-ac perturb"
KEYS = ("run", "param", "values", "linspace", "grid", "scale", "episodes", "seed",
        "deterministic", "max_steps", "worst_case", "R", "out", "plot", "threads")
GRID_KEYS = ("env", "param", "values", "linspace", "scale", "params")
PERCENTILES = (5.0, 50.0, 95.0)


# ---------------------------------------------------------------------------- core
def parameters(env_id: str) -> tuple[str, ...]:
    """The physical parameters of the batched classic-control or MuJoCo env of gymnasium id
    ``env_id`` (any other ``Perturbable`` env: its ``param_names``)."""
    if env_id in CLASSIC:
        return CLASSIC[env_id].PARAMS
    from robust_ac.envs.mujoco_batch import MUJOCO

    return MUJOCO[env_id].param_list()


def linspace(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, both ends included (numpy's
    ``linspace``; ``arange`` would silently drop the upper bound)."""
    try:
        return perturbed.linspace(start, stop, num)
    except ValueError as err:
        raise ConfigError(f"invalid config: {err}") from None


def check_values(env: Perturbable, param: str, values: Sequence[float]) -> None:
    """Raise ``ValueError`` (the env's message) unless every value of ``param`` is allowed."""
    perturbed.check_grid(env, perturbed.Grid.of(**{param: [float(v) for v in values]}))


def perturbed_returns(env: Perturbable, act: Act, param: str,
                      values: Sequence[float] | Tensor, episodes: int, max_steps: int,
                      generator: torch.Generator) -> Tensor:
    """The undiscounted return ``(V, episodes)`` of one episode per copy at each of the ``V``
    values of ``param``, every other parameter as in ``env``: ``perturbed.grid_returns`` (one
    batch of ``V × episodes`` copies whose rows carry their physics, every value from the same
    ``episodes`` initial states, the first draw from ``generator``). ``env`` is not
    modified."""
    vals = [float(v) for v in torch.as_tensor(values, dtype=torch.float64).reshape(-1)]
    if not vals:
        raise ValueError("perturbed_returns needs at least one value")
    check_values(env, param, vals)
    return perturbed.grid_returns(env, act, [{param: v} for v in vals], episodes, max_steps,
                                  generator)


def policy_actor(policy: Any, env: Perturbable, deterministic: bool,
                 generator: torch.Generator) -> Act:
    """States -> actions of a saved policy: the most likely action (a Gaussian policy's
    clipped mean) where ``deterministic`` (as the evaluator's greedy return), else a draw
    from π (one uniform per copy from ``generator``, or Gaussian noise for Box actions)."""
    return perturbed.policy_act(policy, env, "greedy" if deterministic else "sampled",
                                generator)


@dataclass
class Sweep:
    """One run's returns (and worst-case J, where computed) over the values of one
    parameter."""

    env_id: str
    param: str
    nominal: float  # the run's own value of ``param``
    values: np.ndarray  # absolute values (V,)
    returns: np.ndarray  # undiscounted returns (V, episodes)
    scale: bool = False  # whether the values were given as factors of ``nominal``
    run: Path | None = None
    given: np.ndarray | None = None  # the values as given (factors where ``scale``)
    R: float | None = None  # the radius of the worst-case J (None: not computed)
    J: np.ndarray | None = None  # worst-case J (V,) and its interval
    J_low: np.ndarray | None = None
    J_high: np.ndarray | None = None
    algo: str = "?"  # the run's method: algo.name and algo.train_R of its config.yaml
    train_R: float = math.nan
    deterministic: bool = True

    def __post_init__(self) -> None:
        if self.given is None:
            self.given = self.values / self.nominal if self.scale else self.values

    @property
    def x(self) -> np.ndarray:
        """The values as given: factors where ``scale``, else absolute."""
        assert self.given is not None
        return self.given

    @property
    def factors(self) -> np.ndarray:
        """The values over the run's own value (as given where ``scale``)."""
        return self.x if self.scale else self.values / self.nominal

    @property
    def mean(self) -> np.ndarray:
        return self.returns.mean(1)

    @property
    def std(self) -> np.ndarray:
        """The standard deviation over episodes (ddof 1)."""
        return self.returns.std(1, ddof=1)

    @property
    def method(self) -> tuple[str, float]:
        """``(algo name, train R)``: what the runs of one curve share (seeds differ)."""
        return self.algo, self.train_R


# ---------------------------------------------------------------------------- run dirs
@dataclass
class RunConfig:
    """What perturb reads of a run's ``config.yaml``."""

    env_cfg: Any
    gamma: float
    R: float | None
    algo: str
    train_R: float
    worst_case: perturbed.WorstCaseSettings


_NO_PARAMETERS = ("garnet", "toy_text", "npz")  # env kinds whose envs have no physics


def _run_config(run_dir: Path) -> RunConfig:
    """The run's env config, discount, R, method and ``eval.*`` settings (``ConfigError``
    where the run dir holds no config, or its env has no physical parameters)."""
    from omegaconf import OmegaConf

    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"invalid config: run={str(run_dir)!r} holds no config.yaml; "
                          "allowed: a run directory of train.py")
    try:
        cfg = OmegaConf.load(path)
        env_cfg, gamma = cfg.env, float(cfg.gamma)
        kind, name = env_cfg.get("kind"), str(env_cfg.name)

        def get(key: str, default: Any) -> Any:
            return OmegaConf.select(cfg, key, default=default)

        R = get("R", None)
        defaults = perturbed.WorstCaseSettings()
        settings = perturbed.WorstCaseSettings(
            starts=int(get("eval.starts", defaults.starts)),
            rollouts=int(get("eval.rollouts", defaults.rollouts)),
            candidates=int(get("eval.candidates", defaults.candidates)),
            max_steps=int(get("eval.max_steps", defaults.max_steps)),
            level=float(get("eval.level", defaults.level)),
            tail=float(get("eval.tail", defaults.tail)))
        train_R = get("algo.train_R", None)
        run = RunConfig(env_cfg, gamma, None if R is None else float(R),
                        str(get("algo.name", "?")),
                        math.nan if train_R is None else float(train_R), settings)
    except Exception as err:  # a broken or foreign config.yaml
        raise ConfigError(f"invalid config: run={str(run_dir)!r}: config.yaml is not a run "
                          f"config ({type(err).__name__}: {err})") from err
    if kind == "gym" and name in CLASSIC:
        from robust_ac.envs import ALIASES

        short = {v: k for k, v in ALIASES.items()}.get(name, name)
        raise ConfigError(f"invalid config: run={str(run_dir)!r} trained on {name} through "
                          f"env=gym (gymnasium's own env, stepped row by row), whose physics "
                          f"perturb cannot move; retrain with env={short} (the batched port "
                          "of the same env, which it can)")
    if kind in _NO_PARAMETERS:
        raise ConfigError(f"invalid config: run={str(run_dir)!r} trained on env {name} (kind "
                          f"{kind}), which has no physical parameters; allowed: a run on an "
                          "env with physical parameters (env=cartpole, acrobot, mountaincar, "
                          "pendulum)")
    return run


@dataclass
class Prepared:
    """A run dir checked and loaded: its env, policy and the absolute values to try."""

    run: Path
    env: Perturbable
    policy: Any
    nominal: float
    values: list[float]  # absolute
    given: list[float]  # as given (factors where ``scale``)
    max_steps: int
    config: RunConfig | None = None
    R: float | None = None  # the radius of the worst-case J (None: none computed)


def prepare(run_dir: str | Path, param: str, values: Sequence[float], scale: bool,
            max_steps: int | None = None, env_id: str | None = None,
            worst_case: bool = True, R: float | None = None) -> Prepared:
    """Check a run dir (config, a ``Perturbable`` env, parameter, values, policy) before any
    work; raises ``ConfigError`` with one line naming what is wrong. ``env_id``: the env a
    grid is for. ``worst_case``: also the worst-case J, at ``R`` (default: the run's R)."""
    from robust_ac.envs import make

    run = Path(run_dir)
    rc = _run_config(run)
    try:
        env = make(rc.env_cfg, rc.gamma, torch.Generator()).env
    except Exception as err:  # an env that cannot be built here
        raise ConfigError(f"invalid config: run={str(run)!r}: its env cannot be built "
                          f"({type(err).__name__}: {' '.join(str(err).split())})") from err
    name = str(getattr(env, "name", rc.env_cfg.name))
    if not isinstance(env, Perturbable):
        raise ConfigError(f"invalid config: run={str(run)!r} trained on env {name}, which has "
                          "no physical parameters; allowed: a run on an env with physical "
                          "parameters (env=cartpole, acrobot, mountaincar, pendulum, hopper, "
                          "walker2d, halfcheetah, inverted_pendulum)")
    if env_id is not None and name != env_id:
        raise ConfigError(f"invalid config: the grid is for {env_id}; run={str(run)!r} "
                          f"trained on {name}")
    if param not in env.param_names:
        raise ConfigError(f"invalid config: param={param!r} is not a parameter of "
                          f"{name}; allowed: {', '.join(env.param_names)}")
    nominal = float(env.params[param])
    absolute = [float(v) * nominal if scale else float(v) for v in values]
    for given, v in zip(values, absolute, strict=True):
        try:
            check_values(env, param, [v])
        except ValueError as err:
            shown = f"{given!r} (x {nominal:g} = {v!r})" if scale else f"{given!r}"
            raise ConfigError(f"invalid config: values: {param}={shown} for run="
                              f"{str(run)!r}: {err}") from None
    radius = _radius(run, rc, env, R) if worst_case else None
    policy = _fitting_policy(run, env, name)
    limit = getattr(env, "max_episode_steps", None)
    steps = max_steps if max_steps is not None else (limit or rc.worst_case.max_steps)
    return Prepared(run, env, policy, nominal, absolute, [float(v) for v in values],
                    int(steps), rc, radius)


def _radius(run: Path, rc: RunConfig, env: Perturbable, R: float | None) -> float:
    """The worst-case J's radius: ``R``, else the run's (checked)."""
    radius = R if R is not None else rc.R
    if radius is None:
        raise ConfigError(f"invalid config: run={str(run)!r}: its config.yaml has no R; "
                          "allowed: R=<radius> or worst_case=false")
    try:
        RContamination(radius)
    except ValueError as err:
        raise ConfigError(f"invalid config: R={radius!r}: {err}") from None
    if not env.can_terminate and rc.worst_case.candidates < 1:
        raise ConfigError(f"invalid config: run={str(run)!r}: eval.candidates=0 on an env "
                          "that cannot terminate leaves nature no state; allowed: "
                          "worst_case=false")
    return float(radius)


def _fitting_policy(run: Path, env: Perturbable, name: str) -> Any:
    """The run's ``policy.pt``, checked to fit ``env``."""
    from robust_ac.policy_io import load_policy

    try:
        loaded = load_policy(run)
    except FileNotFoundError as err:
        raise ConfigError(f"invalid config: run={str(run)!r}: {err}") from None
    except Exception as err:  # an unreadable policy.pt
        raise ConfigError(f"invalid config: run={str(run)!r}: policy.pt cannot be loaded "
                          f"({type(err).__name__}: {err})") from err
    spec = loaded.policy.spec
    space = env.action_space  # Discrete: n actions; Box: its dimension (a Gaussian policy)
    if isinstance(space, gym.spaces.Discrete):
        n_actions = int(space.n)
    else:
        assert isinstance(space, gym.spaces.Box)
        n_actions = int(np.prod(space.shape))
    n_inputs = obs_dim(env.observation_space)
    if spec["index_input"] or spec["n_inputs"] != n_inputs or spec["n_actions"] != n_actions:
        raise ConfigError(f"invalid config: run={str(run)!r}: its policy.pt does not fit "
                          f"{name} (policy for env {loaded.env_id}, {spec['n_inputs']} "
                          f"inputs, {spec['n_actions']} actions)")
    return loaded.policy


def sweep(prepared: Prepared, param: str, scale: bool, episodes: int = 100, seed: int = 0,
          deterministic: bool = True) -> Sweep:
    """The returns of a prepared run at its values, seeded, and the worst-case J where
    ``prepared.R`` is set (``perturbed.evaluate_grid``)."""
    mode = "greedy" if deterministic else "sampled"
    rc = prepared.config
    settings = rc.worst_case if rc is not None else perturbed.WorstCaseSettings()
    res = perturbed.evaluate_grid(
        prepared.env, prepared.policy, perturbed.Grid.of(**{param: prepared.values}),
        episodes=episodes, max_steps=prepared.max_steps, modes=(mode,), R=prepared.R,
        worst_case=settings if prepared.R is not None else None, seed=seed)
    computed = res.worst_case is not None
    return Sweep(str(getattr(prepared.env, "name", "?")), param, prepared.nominal,
                 np.asarray(prepared.values), res.returns[mode], scale, prepared.run,
                 np.asarray(prepared.given), R=prepared.R,
                 J=res.J if computed else None, J_low=res.J_low if computed else None,
                 J_high=res.J_high if computed else None,
                 algo=rc.algo if rc is not None else "?",
                 train_R=rc.train_R if rc is not None else math.nan,
                 deterministic=deterministic)


def perturb_run(run_dir: str | Path, param: str, values: Sequence[float], *,
                scale: bool = False, episodes: int = 100, seed: int = 0,
                deterministic: bool = True, max_steps: int | None = None,
                worst_case: bool = False, R: float | None = None) -> Sweep:
    """A saved run's undiscounted return over ``episodes`` episodes at each value of
    ``param`` (absolute values, or factors of the run's own value where ``scale``), and
    where ``worst_case`` the worst-case J at ``R`` (default: the run's R)."""
    prepared = prepare(run_dir, param, values, scale, max_steps, worst_case=worst_case, R=R)
    return sweep(prepared, param, scale, episodes, seed, deterministic)


# ---------------------------------------------------------------------------- output
def _f(x: float) -> str:
    return repr(float(x))


def write_csv(result: Sweep, path: str | Path) -> None:
    """``value, mean, std, episodes, factor`` per value, and where computed ``R,
    worst_case_J, worst_case_J_low, worst_case_J_high``."""
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        head = ["value", "mean", "std", "episodes", "factor"]
        if result.J is not None:
            head += ["R", "worst_case_J", "worst_case_J_low", "worst_case_J_high"]
        w.writerow(head)
        for i, (v, m, s, r) in enumerate(zip(result.values, result.mean, result.std,
                                             result.factors, strict=True)):
            row = [_f(v), _f(m), _f(s), result.returns.shape[1], _f(r)]
            if result.J is not None:
                assert result.J_low is not None and result.J_high is not None
                row += [_f(result.R or 0.0), _f(result.J[i]), _f(result.J_low[i]),
                        _f(result.J_high[i])]
            w.writerow(row)


def _json_number(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


def sweep_record(result: Sweep) -> dict[str, Any]:
    """One run's results as a JSON-ready dict (non-finite numbers as null)."""
    points = []
    for i in range(len(result.values)):
        point: dict[str, Any] = {
            "value": float(result.values[i]), "factor": float(result.factors[i]),
            "mean": _json_number(result.mean[i]), "std": _json_number(result.std[i])}
        if result.J is not None:
            assert result.J_low is not None and result.J_high is not None
            point.update(worst_case_J=_json_number(result.J[i]),
                         worst_case_J_low=_json_number(result.J_low[i]),
                         worst_case_J_high=_json_number(result.J_high[i]))
        points.append(point)
    return {"run": str(result.run) if result.run else None, "env": result.env_id,
            "param": result.param, "trained_value": result.nominal, "scale": result.scale,
            "episodes": int(result.returns.shape[1]), "deterministic": result.deterministic,
            "algo": result.algo, "train_R": _json_number(result.train_R), "R": result.R,
            "points": points}


def write_json(result: Sweep, path: str | Path) -> None:
    Path(path).write_text(json.dumps(sweep_record(result), indent=1) + "\n")


def group_by_method(results: Sequence[Sweep]) -> dict[tuple[str, float], list[Sweep]]:
    """The runs grouped by method ``(algo name, train R)`` (seeds differ within a group), in
    the order each method first appears; train R compared to 12 digits."""
    groups: dict[tuple[str, float], list[Sweep]] = {}
    for r in results:
        key = (r.algo, r.train_R if math.isnan(r.train_R) else round(r.train_R, 12))
        match = next((k for k in groups if k[0] == key[0] and (
            k[1] == key[1] or (math.isnan(k[1]) and math.isnan(key[1])))), key)
        groups.setdefault(match, []).append(r)
    return groups


def method_label(method: tuple[str, float], runs: int) -> str:
    algo, train_R = method
    R = "?" if math.isnan(train_R) else f"{train_R:g}"
    return f"{algo}, train R = {R} ({runs} seed{'s' if runs != 1 else ''})"


def band(results: Sequence[Sweep], what: str = "mean"
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p5, median, p95)`` over runs of each run's mean return (``what="J"``: of its
    worst-case J), per value."""
    rows = np.stack([r.mean if what == "mean" else r.J for r in results])  # type: ignore[misc]
    lo, med, hi = np.percentile(rows, PERCENTILES, axis=0)
    return lo, med, hi


def write_band_csv(results: Sequence[Sweep], path: str | Path) -> None:
    """Per method (algo, train R) and value: ``algo, train_R, factor | value, median, p5,
    p95, runs`` of the runs' mean returns, and where computed ``J_median, J_p5, J_p95`` of
    their worst-case J."""
    with_J = all(r.J is not None for r in results)
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        head = ["algo", "train_R", "factor" if results[0].scale else "value", "median", "p5",
                "p95", "runs"]
        w.writerow(head + (["J_median", "J_p5", "J_p95"] if with_J else []))
        for (algo, train_R), runs in group_by_method(results).items():
            lo, med, hi = band(runs)
            J = band(runs, "J") if with_J else None
            for i, x in enumerate(runs[0].x):
                row = [algo, _f(train_R), _f(x), _f(med[i]), _f(lo[i]), _f(hi[i]), len(runs)]
                if J is not None:
                    row += [_f(J[1][i]), _f(J[0][i]), _f(J[2][i])]
                w.writerow(row)


def write_band_json(results: Sequence[Sweep], path: str | Path) -> None:
    """The per-method bands and every run's record, as JSON."""
    with_J = all(r.J is not None for r in results)
    methods = []
    for method, runs in group_by_method(results).items():
        lo, med, hi = band(runs)
        entry: dict[str, Any] = {
            "algo": method[0], "train_R": _json_number(method[1]),
            "runs": [str(r.run) for r in runs], "x": [float(x) for x in runs[0].x],
            "median": med.tolist(), "p5": lo.tolist(), "p95": hi.tolist()}
        if with_J:
            jlo, jmed, jhi = band(runs, "J")
            entry.update(J_median=jmed.tolist(), J_p5=jlo.tolist(), J_p95=jhi.tolist())
        methods.append(entry)
    first = results[0]
    Path(path).write_text(json.dumps(
        {"env": first.env_id, "param": first.param, "scale": first.scale, "R": first.R,
         "methods": methods, "runs": [sweep_record(r) for r in results]}, indent=1) + "\n")


def _axis_label(result: Sweep) -> str:
    return (f"{result.param} (x its trained value {result.nominal:g})" if result.scale
            else result.param)


def _axes(plt: Any, with_J: bool) -> tuple[Any, list[Any]]:
    if with_J:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.4))
        return fig, [a1, a2]
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    return fig, [ax]


def plot_run(result: Sweep, path: str | Path) -> None:
    """The mean return and a ± one std band against the values, the run's value marked;
    beside it, where computed, the worst-case J and its interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, m, s = result.x, result.mean, result.std
    fig, axes = _axes(plt, result.J is not None)
    ax = axes[0]
    ax.plot(x, m, color="C0", marker="o", ms=3, lw=1.6,
            label=f"mean over {result.returns.shape[1]} episodes")
    ax.fill_between(x, m - s, m + s, color="C0", alpha=0.2, lw=0, label="± one std")
    ax.set_ylabel("undiscounted return")
    if result.J is not None:
        assert result.J_low is not None and result.J_high is not None
        axes[1].plot(x, result.J, color="C3", marker="o", ms=3, lw=1.6,
                     label="worst-case J (Monte Carlo)")
        axes[1].fill_between(x, result.J_low, result.J_high, color="C3", alpha=0.2, lw=0,
                             label="its interval")
        axes[1].set_ylabel(f"worst-case J at R = {result.R:g}")
    for a in axes:
        a.axvline(1.0 if result.scale else result.nominal, color="grey", ls=":", lw=1,
                  label="trained value")
        a.set_xlabel(_axis_label(result))
        a.legend(fontsize=7)
    axes[0].set_title(f"{result.env_id}: {result.run.name if result.run else ''}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_runs(results: Sequence[Sweep], path: str | Path) -> None:
    """One curve per method (algo, train R): the median over its seeds of the mean return
    and their 5-95 % band, a legend naming the methods; beside it, where computed, the same
    for the worst-case J."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = results[0]
    with_J = all(r.J is not None for r in results)
    fig, axes = _axes(plt, with_J)
    for k, (method, runs) in enumerate(group_by_method(results).items()):
        color = f"C{k % 10}"
        label = method_label(method, len(runs))
        for a, what in zip(axes, ["mean", "J"], strict=False):
            lo, med, hi = band(runs, what)
            a.plot(runs[0].x, med, color=color, marker="o", ms=3, lw=1.6, label=label)
            a.fill_between(runs[0].x, lo, hi, color=color, alpha=0.2, lw=0)
    axes[0].set_ylabel(f"mean return ({first.returns.shape[1]} episodes)")
    if with_J:
        axes[1].set_ylabel(f"worst-case J at R = {first.R:g}")
    for a in axes:
        if first.scale or len({r.nominal for r in results}) == 1:
            a.axvline(1.0 if first.scale else first.nominal, color="grey", ls=":", lw=1,
                      label="trained value")
        a.set_xlabel(_axis_label(first))
        a.legend(fontsize=7, title="median, 5-95 % over seeds", title_fontsize=7)
    axes[0].set_title(f"{first.env_id}: {first.param}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------- CLI
@dataclass
class Options:
    """A checked command line."""

    runs: list[Path]
    param: str
    values: list[float]
    scale: bool = False
    episodes: int = 100
    seed: int = 0
    deterministic: bool = True
    max_steps: int | None = None
    out: Path = field(default_factory=lambda: Path("."))
    plot: bool = True
    threads: int = 1
    env: str | None = None  # the grid's env id
    worst_case: bool = True
    R: float | None = None  # the worst-case J's radius (None: each run's R)
    axes: dict[str, list[float]] | None = None  # a 2-D grid's absolute values per name


def grid_dir() -> Path:
    """``configs/perturb`` (or its copy in the wheel)."""
    from robust_ac.cli import CONFIG_DIR

    return Path(CONFIG_DIR) / "perturb"


def grids() -> list[str]:
    """The names of the standard grids."""
    return sorted(p.stem for p in grid_dir().glob("*.yaml"))


def load_grid(name: str) -> dict[str, Any]:
    """A grid file of ``configs/perturb`` as a dict (``ConfigError`` for an unknown name)."""
    path = grid_dir() / f"{name}.yaml"
    if not name or "/" in name or not path.is_file():
        raise ConfigError(f"invalid config: grid={name!r}; allowed: {', '.join(grids())}")
    data = yaml.safe_load(path.read_text()) or {}
    extra = sorted(set(data) - set(GRID_KEYS))
    if extra:
        raise ConfigError(f"invalid config: grid={name!r} has unknown keys {extra}; "
                          f"allowed: {', '.join(GRID_KEYS)}")
    return dict(data)


def grid_axes(spec: dict[str, Any], name: str) -> dict[str, list[float]]:
    """The absolute values of each axis of a grid file: ``params: {name: [start, stop,
    num], ...}`` (one or two axes, ``linspace``: both ends) or ``param`` with ``values`` /
    ``linspace`` (one axis)."""
    if spec.get("params") is None:
        return {str(spec.get("param")): _values(spec)}
    params = spec["params"]
    if not isinstance(params, dict) or not 1 <= len(params) <= 2:
        raise ConfigError(f"invalid config: grid={name!r}: params={params!r}; allowed: one or "
                          "two {name: [start, stop, num]}")
    return {str(k): _values({"linspace": v}) for k, v in params.items()}


def parse_overrides(argv: Sequence[str]) -> dict[str, Any]:
    """``key=value`` arguments (Hydra's override grammar) as a dict; ``a,b`` means ``[a,b]``."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ChoiceSweep, OverrideType
    from hydra.errors import HydraException

    try:
        overrides = OverridesParser.create().parse_overrides(list(argv))
    except HydraException as err:
        raise ConfigError(f"invalid config: {' '.join(str(err).split())}") from None
    out: dict[str, Any] = {}
    for o in overrides:
        key = o.key_or_group
        if o.type != OverrideType.CHANGE or key not in KEYS or o.package:
            raise ConfigError(f"invalid config: {o.input_line!r}: {key} is not a key; "
                              f"allowed: {', '.join(KEYS)}")
        value = o.value()
        if isinstance(value, ChoiceSweep):
            value = list(value.list)
        elif o.is_sweep_override():
            raise ConfigError(f"invalid config: {o.input_line!r}; allowed: a value or a list "
                              "[a,b,...] (for a grid: linspace=[start,stop,num], which keeps "
                              "both ends)")
        out[key] = value
    return out


def _bool(key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"invalid config: {key}={v!r}; allowed: true | false")
    return v


def _int(key: str, v: Any, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ConfigError(f"invalid config: {key}={v!r}; allowed: an int >= {low}")
    return v


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _values(spec: dict[str, Any]) -> list[float]:
    """The grid's values from ``values`` or ``linspace``."""
    if spec.get("values") is not None and spec.get("linspace") is not None:
        raise ConfigError("invalid config: values= and linspace= both given; allowed: one")
    if spec.get("linspace") is not None:
        ls = spec["linspace"]
        if not isinstance(ls, list) or len(ls) != 3 or not all(_number(x) for x in ls[:2]):
            raise ConfigError(f"invalid config: linspace={ls!r}; allowed: [start,stop,num]")
        return linspace(ls[0], ls[1], ls[2])
    vals = spec.get("values")
    if vals is None:
        raise ConfigError("invalid config: no values; allowed: values=[v1,v2,...], "
                          "linspace=[start,stop,num] or grid=<name>")
    vals = vals if isinstance(vals, list) else [vals]
    if not vals or not all(_number(v) for v in vals):
        raise ConfigError(f"invalid config: values={vals!r}; allowed: a list of finite numbers")
    return [float(v) for v in vals]


def parse(argv: Sequence[str]) -> Options:
    """The checked options of a command line (``ConfigError`` with one line)."""
    cli = parse_overrides(argv)
    spec: dict[str, Any] = {}
    if cli.get("grid") is not None:
        spec = load_grid(str(cli["grid"]))
        if "values" in cli:
            spec.pop("linspace", None)
        if "linspace" in cli:
            spec.pop("values", None)
    spec.update({k: v for k, v in cli.items() if k != "grid"})
    axes = None
    if spec.get("params") is not None:  # a 2-D grid file
        axes = grid_axes(spec, str(cli.get("grid")))
        spec["param"] = next(iter(axes))
        spec["values"] = axes[spec["param"]]
        spec.pop("linspace", None)
    runs = spec.get("run")
    runs = runs if isinstance(runs, list) else [runs]
    if not runs or any(r is None or r == "" for r in runs):
        raise ConfigError("invalid config: no run; allowed: run=<run dir> or run=[dirA,...]")
    if not isinstance(spec.get("param"), str):
        raise ConfigError(f"invalid config: param={spec.get('param')!r}; allowed: a parameter "
                          "name (CartPole: length, masspole, masscart, force_mag, gravity)")
    max_steps = spec.get("max_steps")
    R = spec.get("R")
    if R is not None and not (_number(R) and 0.0 <= R < 1.0):
        raise ConfigError(f"invalid config: R={R!r}; allowed: a number in [0, 1) or null "
                          "(each run's R)")
    return Options(
        runs=[Path(str(r)) for r in runs], param=spec["param"], values=_values(spec),
        scale=_bool("scale", spec.get("scale", False)),
        episodes=_int("episodes", spec.get("episodes", 100), 2),
        seed=_int("seed", spec.get("seed", 0), 0),
        deterministic=_bool("deterministic", spec.get("deterministic", True)),
        max_steps=None if max_steps is None else _int("max_steps", max_steps, 1),
        out=Path(str(spec.get("out", "."))), plot=_bool("plot", spec.get("plot", True)),
        threads=_int("threads", spec.get("threads", 1), 1), env=spec.get("env"),
        worst_case=_bool("worst_case", spec.get("worst_case", True)),
        R=None if R is None else float(R), axes=axes)


def _check_runs(opts: Options) -> list[Prepared]:
    """Every run dir checked and loaded before any work; all of one env."""
    if opts.plot and importlib.util.find_spec("matplotlib") is None:
        raise ConfigError("invalid config: plot=true needs matplotlib (pip install -e "
                          "'.[plots]'); allowed: plot=false for the CSV alone")
    prepared = [prepare(r, opts.param, opts.values, opts.scale, opts.max_steps, opts.env,
                        opts.worst_case, opts.R) for r in opts.runs]
    envs = sorted({str(getattr(p.env, "name", "?")) for p in prepared})
    if len(envs) > 1:
        raise ConfigError(f"invalid config: the runs trained on different envs "
                          f"({', '.join(envs)}); allowed: runs of one env")
    radii = sorted({p.R for p in prepared if p.R is not None})
    if len(radii) > 1:
        raise ConfigError(f"invalid config: the runs were evaluated at different R "
                          f"({', '.join(f'{r:g}' for r in radii)}); allowed: R=<one radius> "
                          "for all of them, or worst_case=false")
    for p in prepared:
        if not os.access(p.run, os.W_OK):
            raise ConfigError(f"invalid config: run={str(p.run)!r} is not writable")
    return prepared


def _report(result: Sweep) -> str:
    """A short table of one run's results."""
    head = (f"{result.run}  ({result.env_id}, {result.param}, trained at {result.nominal:g}; "
            f"{result.algo}, train R = {result.train_R:g})")
    rows = []
    for i, (v, f, m, s) in enumerate(zip(result.values, result.factors, result.mean,
                                         result.std, strict=True)):
        row = f"  {result.param}={v:<10.6g} x{f:<6.3g} return {m:10.4g} ± {s:<8.3g}"
        if result.J is not None and result.J_low is not None and result.J_high is not None:
            row += (f" worst-case J (R = {result.R:g}) {result.J[i]:10.4g} "
                    f"[{result.J_low[i]:.4g}, {result.J_high[i]:.4g}]")
        rows.append(row.rstrip())
    return "\n".join([head, *rows])


def run(opts: Options) -> list[Any]:
    """Simulate and write every output of a checked command line."""
    torch.set_num_threads(opts.threads)
    prepared = _check_runs(opts)
    if opts.axes is not None and len(opts.axes) == 2:
        return [run_grid(p, opts) for p in prepared]
    results = [sweep(p, opts.param, opts.scale, opts.episodes, opts.seed, opts.deterministic)
               for p in prepared]
    name = f"perturb_{opts.param}"
    for res in results:
        assert res.run is not None
        write_csv(res, res.run / f"{name}.csv")
        write_json(res, res.run / f"{name}.json")
        written = [res.run / f"{name}.csv", res.run / f"{name}.json"]
        if opts.plot:
            plot_run(res, res.run / f"{name}.png")
            written.append(res.run / f"{name}.png")
        print(_report(res))
        print(f"  wrote {', '.join(map(str, written))}")
    if len(results) > 1:
        opts.out.mkdir(parents=True, exist_ok=True)
        write_band_csv(results, opts.out / f"{name}.csv")
        write_band_json(results, opts.out / f"{name}.json")
        if opts.plot:
            plot_runs(results, opts.out / f"{name}.png")
        groups = group_by_method(results)
        methods = "; ".join(method_label(m, len(r)) for m, r in groups.items())
        print(f"median and 5-95 % over seeds, per method ({methods}): {opts.out / name}.csv, "
              f"{opts.out / name}.json" + (f", {opts.out / name}.png" if opts.plot else ""))
    return results


# ---------------------------------------------------------------------------- 2-D grids
def run_grid(prepared: Prepared, opts: Options) -> perturbed.GridResult:
    """A run's returns (and worst-case J) at every point of a 2-D grid, written to
    ``perturb_<a>_<b>.csv`` (one row per point), ``.json`` (the points, the grid's average
    and worst case) and ``.png`` (heat maps), and printed."""
    assert opts.axes is not None
    env, run_dir = prepared.env, prepared.run
    for name, values in opts.axes.items():
        if name not in env.param_names:
            raise ConfigError(f"invalid config: param={name!r} is not a parameter of "
                              f"{getattr(env, 'name', '?')}; allowed: "
                              f"{', '.join(env.param_names)}")
        try:
            check_values(env, name, values)
        except ValueError as err:
            raise ConfigError(f"invalid config: values of {name}: {err}") from None
    mode = "greedy" if opts.deterministic else "sampled"
    rc = prepared.config
    settings = rc.worst_case if rc is not None else perturbed.WorstCaseSettings()
    res = perturbed.evaluate_grid(
        env, prepared.policy, perturbed.Grid.of(**opts.axes), episodes=opts.episodes,
        max_steps=prepared.max_steps, modes=(mode,), R=prepared.R,
        worst_case=settings if prepared.R is not None else None, seed=opts.seed)
    stem = run_dir / ("perturb_" + "_".join(opts.axes))
    rows = res.rows()
    with stem.with_suffix(".csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary = res.summary(mode)
    record = {"run": str(run_dir), "env": str(getattr(env, "name", "?")),
              "axes": opts.axes, "nominal": {k: env.params[k] for k in opts.axes},
              "episodes": opts.episodes, "R": prepared.R,
              "algo": rc.algo if rc is not None else "?", "summary": summary,
              "points": [{k: _json_number(v) for k, v in r.items()} for r in rows]}
    stem.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    written = [stem.with_suffix(".csv"), stem.with_suffix(".json")]
    if opts.plot:
        plot_grid(res, mode, stem.with_suffix(".png"), f"{record['env']}: {run_dir.name}")
        written.append(stem.with_suffix(".png"))
    print(_grid_report(res, mode, record))
    print(f"  wrote {', '.join(map(str, written))}")
    return res


def _grid_report(res: perturbed.GridResult, mode: str, record: dict[str, Any]) -> str:
    """The grid's table of mean returns, its average and its worst case."""
    a, b = res.grid.names
    table = res.table(mode)
    head = f"{record['run']}  ({record['env']}, {record['algo']}; {mode} return, rows {a}, " \
           f"columns {b})"
    lines = [head, "  " + " " * 10 + "".join(f"{v:>9.3g}" for v in res.grid.axes[b])]
    for v, row in zip(res.grid.axes[a], table, strict=True):
        lines.append(f"  {v:<10.4g}" + "".join(f"{x:>9.4g}" for x in row))
    s = record["summary"]
    lines.append(f"  average {s['average']:.6g}, worst {s['worst']:.6g} at {s['worst_point']}")
    if "worst_case_J_average" in s:
        lines.append(f"  worst-case J (R = {res.R:g}): average {s['worst_case_J_average']:.6g},"
                     f" lowest {s['worst_case_J_worst']:.6g}")
    return "\n".join(lines)


def plot_grid(res: perturbed.GridResult, mode: str, path: str | Path, title: str) -> None:
    """Heat maps of the mean return (and, where computed, the worst-case J) over the grid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = res.grid.names
    maps = [(res.table(mode), f"{mode} return")]
    if res.worst_case is not None:
        maps.append((res.J.reshape(res.grid.shape), f"worst-case J at R = {res.R:g}"))
    fig, axes = plt.subplots(1, len(maps), figsize=(4.6 * len(maps), 3.8), squeeze=False)
    ya, xb = res.grid.axes[a], res.grid.axes[b]
    for ax, (values, label) in zip(axes[0], maps, strict=True):
        im = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis",
                       extent=(xb[0], xb[-1], ya[0], ya[-1]))
        fig.colorbar(im, ax=ax, label=label)
        ax.set_xlabel(b)
        ax.set_ylabel(a)
    axes[0][0].set_title(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point; a failure is one line on stderr and exit status 2."""
    args = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in args):
        print(f"usage: python -m robust_ac.perturb key=value ...\n\n{__doc__ or ''}\n"
              f"grids: {', '.join(grids())}")
        return
    try:
        flags = [a for a in args if a.startswith("-")]
        if flags:
            raise ConfigError(f"unknown option {flags[0]}; usage: python -m robust_ac.perturb "
                              "key=value ... (--help for more)")
        run(parse(args))
    except (ConfigError, OSError) as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        line = " ".join(str(err).split())
        print(f"{PROG}: {line}", file=sys.stderr, flush=True)
        sys.exit(2)


__all__ = [
    "Options",
    "Prepared",
    "RunConfig",
    "Sweep",
    "band",
    "check_values",
    "grid_axes",
    "group_by_method",
    "linspace",
    "load_grid",
    "main",
    "method_label",
    "parameters",
    "parse",
    "perturb_run",
    "perturbed_returns",
    "plot_grid",
    "plot_run",
    "plot_runs",
    "policy_actor",
    "prepare",
    "run",
    "run_grid",
    "sweep",
    "sweep_record",
    "write_band_csv",
    "write_band_json",
    "write_csv",
    "write_json",
]

if __name__ == "__main__":
    main()
