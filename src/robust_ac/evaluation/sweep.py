"""The perturbation sweep of a saved run: its return (and worst-case J) as physics moves.

The robustness protocol of the deep robust-RL literature: a saved policy's undiscounted
return as one physical parameter of its env moves away from the value it was trained at, and
beside it the worst-case J under R-contamination at each value. Any env with physical
parameters (a ``robust_ac.envs.protocol.Perturbable`` env: the batched classic-control envs,
``robust_ac.envs.classic`` ``PARAMS``) works. For each run dir, the env is rebuilt from the
run's config (``env.*``, read through ``robust_ac.run_dir``), the policy is ``policy.pt``
(``robust_ac.load_policy``), and the grid is evaluated by ``robust_ac.evaluation.perturbed``:
``episodes`` episodes at each of the ``V`` values run as ONE batch of ``V × episodes`` copies
whose state rows carry their own physics (one Python loop over time steps, none over copies
or values); the worst-case J at each value is the Monte-Carlo evaluator's (``mc_worst_case``,
with the run's ``eval.*`` settings and its R unless ``R`` is given) on an env with that
value.

Every value gets the same ``episodes`` initial states (common random numbers: the curve's
differences are the physics', not the start states'), drawn first from a generator seeded
with ``seed``, exactly as ``nominal_returns`` draws them. So with ``deterministic=True`` (the
greedy, arg-max action: the default) the returns at the nominal value are those of
``nominal_returns`` on the unperturbed env with the same seed, episode for episode; with
``deterministic=False`` (actions sampled from π) they agree within Monte-Carlo error only
(the action draws are batched differently). The worst-case J (of the sampled policy π) at the
run's own value is the ``robust/worst_case_J`` that ``MonteCarloEvaluator`` gives with the
same seed and settings.

``prepare`` checks a run dir before any work (``ConfigError`` of one line), ``sweep`` runs a
prepared one over one parameter, ``sweep_grid`` over a 2-D grid; ``perturb_run`` does both
steps. The outputs are ``robust_ac.report``'s, the command line ``robust_ac.tools.perturb``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from omegaconf import OmegaConf
from torch import Tensor

from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.protocol import Perturbable, obs_dim
from robust_ac.errors import ConfigError
from robust_ac.evaluation import perturbed
from robust_ac.run_dir import CONFIG, RunDirError, load_config
from robust_ac.uncertainty import RContamination

Act = Callable[[Tensor], Tensor]  # states (B, ...) -> actions (B, ...)


# ---------------------------------------------------------------------------- core
def parameters(env_id: str) -> tuple[str, ...]:
    """The physical parameters of the batched classic-control or MuJoCo env of gymnasium id
    ``env_id`` (any other ``Perturbable`` env: its ``param_names``)."""
    if env_id in CLASSIC:
        return CLASSIC[env_id].PARAMS
    from robust_ac.envs.mujoco_batch import MUJOCO

    return MUJOCO[env_id].param_list()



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
    algo: str = "?"  # the run's method: algo.name and algo.train_R of its config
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
    """What perturb reads of a run's config."""

    env_cfg: Any
    gamma: float
    R: float | None
    algo: str
    train_R: float
    worst_case: perturbed.WorstCaseSettings


NO_PARAMETERS = ("garnet", "toy_text", "npz")  # env kinds whose envs have no physics


def run_config(run_dir: Path) -> RunConfig:
    """The run's env config, discount, R, method and ``eval.*`` settings (``ConfigError``
    where the run dir holds no config, or its env has no physical parameters)."""
    if not (run_dir / CONFIG).is_file():
        raise ConfigError(f"invalid config: run={str(run_dir)!r} holds no {CONFIG}; "
                          "allowed: a run directory of train.py")
    try:
        try:
            cfg = load_config(run_dir)
        except RunDirError as err:  # the reader's own error: report what it caught
            raise (err.__cause__ if isinstance(err.__cause__, Exception) else err) from None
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
    except Exception as err:  # a broken or foreign config
        raise ConfigError(f"invalid config: run={str(run_dir)!r}: {CONFIG} is not a run "
                          f"config ({type(err).__name__}: {err})") from err
    if kind == "gym" and name in CLASSIC:
        from robust_ac.envs import ALIASES

        short = {v: k for k, v in ALIASES.items()}.get(name, name)
        raise ConfigError(f"invalid config: run={str(run_dir)!r} trained on {name} through "
                          f"env=gym (gymnasium's own env, stepped row by row), whose physics "
                          f"perturb cannot move; retrain with env={short} (the batched port "
                          "of the same env, which it can)")
    if kind in NO_PARAMETERS:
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
    rc = run_config(run)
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
        raise ConfigError(f"invalid config: run={str(run)!r}: its {CONFIG} has no R; "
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
          deterministic: bool = True, progress: perturbed.Progress | None = None) -> Sweep:
    """The returns of a prepared run at its values, seeded, and the worst-case J where
    ``prepared.R`` is set (``perturbed.evaluate_grid``; ``progress`` hears of each stage)."""
    mode = "greedy" if deterministic else "sampled"
    rc = prepared.config
    settings = rc.worst_case if rc is not None else perturbed.WorstCaseSettings()
    res = perturbed.evaluate_grid(
        prepared.env, prepared.policy, perturbed.Grid.of(**{param: prepared.values}),
        episodes=episodes, max_steps=prepared.max_steps, modes=(mode,), R=prepared.R,
        worst_case=settings if prepared.R is not None else None, seed=seed,
        progress=progress)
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


def sweep_grid(prepared: Prepared, axes: dict[str, list[float]], episodes: int = 100,
               seed: int = 0, deterministic: bool = True,
               progress: perturbed.Progress | None = None) -> perturbed.GridResult:
    """A prepared run's returns (and worst-case J, where ``prepared.R`` is set) at every
    point of the grid of ``axes`` (absolute values per parameter; checked first:
    ``ConfigError`` naming a parameter the env lacks or a value it refuses). The returns of
    all points are ONE batch of copies (``perturbed.grid_returns``)."""
    env = prepared.env
    for name, values in axes.items():
        if name not in env.param_names:
            raise ConfigError(f"invalid config: param={name!r} is not a parameter of "
                              f"{getattr(env, 'name', '?')}; allowed: "
                              f"{', '.join(env.param_names)}")
        try:
            check_values(env, name, values)
        except ValueError as err:
            raise ConfigError(f"invalid config: values of {name}: {err}") from None
    mode = "greedy" if deterministic else "sampled"
    rc = prepared.config
    settings = rc.worst_case if rc is not None else perturbed.WorstCaseSettings()
    return perturbed.evaluate_grid(
        env, prepared.policy, perturbed.Grid.of(**axes), episodes=episodes,
        max_steps=prepared.max_steps, modes=(mode,), R=prepared.R,
        worst_case=settings if prepared.R is not None else None, seed=seed,
        progress=progress)


__all__ = ["NO_PARAMETERS", "Act", "Prepared", "RunConfig", "Sweep", "check_values",
           "parameters", "perturb_run", "perturbed_returns", "policy_actor", "prepare",
           "run_config", "sweep", "sweep_grid"]
