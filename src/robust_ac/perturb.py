"""Return under perturbed physics: ``python -m robust_ac.perturb run=<run dir> param=<name> ...``.

The robustness protocol of the deep robust-RL literature: a saved policy's undiscounted
return as one physical parameter of a classic-control env (``robust_ac.envs.classic``
``PARAMS``) moves away from the value it was trained at. For each run dir, the env is rebuilt
from the run's ``config.yaml`` (``env.name``, ``env.params``, ``env.max_episode_steps``), the
policy is ``policy.pt`` (``robust_ac.load_policy``), and ``episodes`` episodes at each of the
``V`` values run as ONE batch of ``V × episodes`` copies with a per-copy parameter tensor
(``perturbed_returns``; one Python loop over time steps, none over copies or values).

Every value gets the same ``episodes`` initial states (common random numbers: the curve's
differences are the physics', not the start states'), drawn first from a generator seeded
with ``seed``, exactly as ``nominal_returns`` draws them. So with ``deterministic=true`` (the
greedy, arg-max action: the default) the returns at the nominal value are those of
``nominal_returns`` on the unperturbed env with the same seed, episode for episode; with
``deterministic=false`` (actions sampled from π) they agree within Monte-Carlo error only
(the action draws are batched differently).

Keys (Hydra override syntax, as ``train.py``)::

    run=<dir> | run=[dirA,dirB,...]   run dirs holding config.yaml and policy.pt (required)
    param=<name>                      one of the env's PARAMS (e.g. length for CartPole)
    values=[v1,v2,...]                the values; or linspace=[start,stop,num] (both ends)
    grid=<name>                       a file of configs/perturb/ (param, scale, linspace)
    scale=false                       false: values are absolute (the default without grid=);
                                      true: factors of the run's own value (the grids' choice)
    episodes=100  seed=0  deterministic=true
    max_steps=null                    null: the env's time limit (CartPole 500, Pendulum 200)
    out=.                             where the combined plot of several runs goes
    plot=true  threads=1

Writes ``perturb_<param>.csv`` (columns value, mean, std, episodes, factor: the absolute value,
the mean and standard deviation of the return over the episodes, their number, and the value
over the run's own value) and ``perturb_<param>.png`` (mean ± one std) into each run dir;
given several run dirs, also ``perturb_<param>.csv`` / ``.png`` in ``out``: the median over
runs of each run's mean return and its 5-95 % band. Every check (keys, values, run dirs,
envs, policies) is made before anything is simulated or written; a failure is one line on
stderr and exit status 2 (``HYDRA_FULL_ERROR=1`` for the traceback).

    python -m robust_ac.perturb run=outputs/.../run param=length values=[0.25,0.5,1.0]
    python -m robust_ac.perturb run=[runs/s0,runs/s1,runs/s2] grid=cartpole_length out=plots
"""

from __future__ import annotations

import csv
import importlib.util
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

from robust_ac.actions import FrozenPolicy, cdf_table, sample_from_cdf
from robust_ac.config import ConfigError
from robust_ac.envs.classic import CLASSIC, ClassicEnv

Act = Callable[[Tensor], Tensor]  # states (B, d + 1) -> actions (B, ...)

PROG = "robust-ac perturb"
KEYS = ("run", "param", "values", "linspace", "grid", "scale", "episodes", "seed",
        "deterministic", "max_steps", "out", "plot", "threads")
GRID_KEYS = ("env", "param", "values", "linspace", "scale")
PERCENTILES = (5.0, 50.0, 95.0)


# ---------------------------------------------------------------------------- core
def parameters(env_id: str) -> tuple[str, ...]:
    """The physical parameters a perturbation may move for gymnasium id ``env_id``."""
    return CLASSIC[env_id].PARAMS


def linspace(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, both ends included (numpy's
    ``linspace``; ``arange`` would silently drop the upper bound)."""
    if isinstance(num, bool) or not isinstance(num, int) or num < 2:
        raise ConfigError(f"invalid config: linspace num={num!r}; allowed: an int >= 2")
    return [float(v) for v in np.linspace(float(start), float(stop), num)]


def _like(env: ClassicEnv, generator: torch.Generator | None, **params: Any) -> ClassicEnv:
    """A new env of ``env``'s class, discount, device and time limit with ``params``."""
    cls: Any = type(env)
    made: ClassicEnv = cls(gamma=env.gamma, generator=generator, device=env.device,
                            max_episode_steps=env.max_episode_steps, **params)
    return made


def check_values(env: ClassicEnv, param: str, values: Sequence[float]) -> None:
    """Raise ``ValueError`` (the env's message) unless every value of ``param`` is allowed."""
    probe = _like(env, None, **env.params)
    for v in values:  # validation only: the simulation is batched over values
        probe.set_params(**{param: float(v)})


def perturbed_returns(env: ClassicEnv, act: Act, param: str, values: Sequence[float] | Tensor,
                      episodes: int, max_steps: int, generator: torch.Generator) -> Tensor:
    """The undiscounted return ``(V, episodes)`` of one episode per copy at each of the ``V``
    values of ``param``, every other parameter as in ``env``.

    One batched env of ``V × episodes`` copies (copy ``v · episodes + e``) with a per-copy
    parameter tensor; every value starts from the same ``episodes`` initial states, the first
    draw from ``generator`` (as ``nominal_returns``). An episode ends at its first terminated
    or truncated step or after ``max_steps`` steps; ended copies leave the batch (the
    per-copy parameter follows). ``act`` maps states to actions and draws its randomness, if
    any, from ``generator``. ``env`` is not modified.
    """
    vals = torch.as_tensor(values, dtype=torch.float64).reshape(-1).to(env.device)
    if vals.numel() == 0 or episodes < 1 or max_steps < 1:
        raise ValueError("perturbed_returns needs at least one value, episodes >= 1 and "
                         f"max_steps >= 1 (got {vals.numel()}, {episodes}, {max_steps})")
    check_values(env, param, vals.tolist())
    batched = _like(env, generator, **env.params)
    start = batched.reset(episodes)
    states = torch.cat([batched.with_physics(start, **{param: float(v)}) for v in vals])
    n = states.shape[0]
    ret = torch.zeros(n, dtype=torch.float64, device=states.device)
    live = torch.arange(n, device=states.device)
    for _ in range(max_steps):
        tr = batched.step(states, act(states))
        ret.index_add_(0, live, tr.rewards.to(torch.float64))
        keep = ~(tr.terminated | tr.truncated)
        states = tr.next_states[keep]
        if not bool(keep.all()):
            live = live[keep]
            if live.numel() == 0:
                break
    return ret.reshape(vals.numel(), episodes)


def policy_actor(policy: Any, env: ClassicEnv, deterministic: bool,
                 generator: torch.Generator) -> Act:
    """States -> actions of a saved policy: the most likely action (a Gaussian policy's
    clipped mean) where ``deterministic`` (as the evaluator's greedy return), else a draw
    from π (one uniform per copy from ``generator``, or Gaussian noise for Box actions)."""
    frozen = FrozenPolicy(policy, env)
    if deterministic:
        return frozen.greedy
    if frozen.continuous:
        return lambda states: frozen.sample(states, generator)
    return lambda states: sample_from_cdf(cdf_table(frozen.probs(states)), generator)


@dataclass
class Sweep:
    """One run's returns over the values of one parameter."""

    env_id: str
    param: str
    nominal: float  # the run's own value of ``param``
    values: np.ndarray  # absolute values (V,)
    returns: np.ndarray  # undiscounted returns (V, episodes)
    scale: bool = False  # whether the values were given as factors of ``nominal``
    run: Path | None = None
    given: np.ndarray | None = None  # the values as given (factors where ``scale``)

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


# ---------------------------------------------------------------------------- run dirs
def _run_env(run_dir: Path) -> tuple[Any, float, int]:
    """The run's env config, discount and ``eval.max_steps`` (``ConfigError`` where the run
    dir holds no config or its env is not classic control)."""
    from omegaconf import OmegaConf

    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"invalid config: run={str(run_dir)!r} holds no config.yaml; "
                          "allowed: a run directory of train.py")
    try:
        cfg = OmegaConf.load(path)
        env_cfg, gamma = cfg.env, float(cfg.gamma)
        kind, name = env_cfg.get("kind"), str(env_cfg.name)
        max_steps = int(OmegaConf.select(cfg, "eval.max_steps", default=2000))
    except Exception as err:  # a broken or foreign config.yaml
        raise ConfigError(f"invalid config: run={str(run_dir)!r}: config.yaml is not a run "
                          f"config ({type(err).__name__}: {err})") from err
    if kind != "classic":
        raise ConfigError(f"invalid config: run={str(run_dir)!r} trained on env {name} (kind "
                          f"{kind}), which has no physical parameters; allowed: a "
                          f"classic-control run ({', '.join(CLASSIC)})")
    return env_cfg, gamma, max_steps


@dataclass
class Prepared:
    """A run dir checked and loaded: its env, policy and the absolute values to try."""

    run: Path
    env: ClassicEnv
    policy: Any
    nominal: float
    values: list[float]  # absolute
    given: list[float]  # as given (factors where ``scale``)
    max_steps: int


def prepare(run_dir: str | Path, param: str, values: Sequence[float], scale: bool,
            max_steps: int | None = None, env_id: str | None = None) -> Prepared:
    """Check a run dir (config, classic env, parameter, values, policy) before any work;
    raises ``ConfigError`` with one line naming what is wrong. ``env_id``: the env a grid
    is for."""
    from robust_ac.envs import make
    from robust_ac.policy_io import load_policy

    run = Path(run_dir)
    env_cfg, gamma, eval_steps = _run_env(run)
    env = make(env_cfg, gamma, torch.Generator()).env
    assert isinstance(env, ClassicEnv)
    if env_id is not None and env.name != env_id:
        raise ConfigError(f"invalid config: the grid is for {env_id}; run={str(run)!r} "
                          f"trained on {env.name}")
    if param not in env.PARAMS:
        raise ConfigError(f"invalid config: param={param!r} is not a parameter of "
                          f"{env.name}; allowed: {', '.join(env.PARAMS)}")
    nominal = float(env.params[param])
    absolute = [float(v) * nominal if scale else float(v) for v in values]
    for given, v in zip(values, absolute, strict=True):
        try:
            check_values(env, param, [v])
        except ValueError as err:
            shown = f"{given!r} (x {nominal:g} = {v!r})" if scale else f"{given!r}"
            raise ConfigError(f"invalid config: values: {param}={shown} for run="
                              f"{str(run)!r}: {err}") from None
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
    if spec["index_input"] or spec["n_inputs"] != env.obs_dim or spec["n_actions"] != n_actions:
        raise ConfigError(f"invalid config: run={str(run)!r}: its policy.pt does not fit "
                          f"{env.name} (policy for env {loaded.env_id}, {spec['n_inputs']} "
                          f"inputs, {spec['n_actions']} actions)")
    steps = max_steps if max_steps is not None else (env.max_episode_steps or eval_steps)
    return Prepared(run, env, loaded.policy, nominal, absolute, [float(v) for v in values],
                    int(steps))


def sweep(prepared: Prepared, param: str, scale: bool, episodes: int = 100, seed: int = 0,
          deterministic: bool = True) -> Sweep:
    """The returns of a prepared run at its values (``perturbed_returns``, seeded)."""
    generator = torch.Generator(prepared.env.device).manual_seed(int(seed))
    act = policy_actor(prepared.policy, prepared.env, deterministic, generator)
    returns = perturbed_returns(prepared.env, act, param, prepared.values, episodes,
                                prepared.max_steps, generator)
    return Sweep(prepared.env.name, param, prepared.nominal, np.asarray(prepared.values),
                 returns.cpu().numpy(), scale, prepared.run, np.asarray(prepared.given))


def perturb_run(run_dir: str | Path, param: str, values: Sequence[float], *,
                scale: bool = False, episodes: int = 100, seed: int = 0,
                deterministic: bool = True, max_steps: int | None = None) -> Sweep:
    """A saved run's undiscounted return over ``episodes`` episodes at each value of
    ``param`` (absolute values, or factors of the run's own value where ``scale``)."""
    prepared = prepare(run_dir, param, values, scale, max_steps)
    return sweep(prepared, param, scale, episodes, seed, deterministic)


# ---------------------------------------------------------------------------- output
def write_csv(result: Sweep, path: str | Path) -> None:
    """``value, mean, std, episodes, factor`` per value."""
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["value", "mean", "std", "episodes", "factor"])
        for v, m, s, r in zip(result.values, result.mean, result.std, result.factors,
                              strict=True):
            w.writerow([repr(float(v)), repr(float(m)), repr(float(s)),
                        result.returns.shape[1], repr(float(r))])


def band(results: Sequence[Sweep]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p5, median, p95)`` over runs of each run's mean return, per value."""
    means = np.stack([r.mean for r in results])
    lo, med, hi = np.percentile(means, PERCENTILES, axis=0)
    return lo, med, hi


def write_band_csv(results: Sequence[Sweep], path: str | Path) -> None:
    """``factor | value, median, p5, p95, runs`` per value (factors where ``scale``)."""
    lo, med, hi = band(results)
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["factor" if results[0].scale else "value", "median", "p5", "p95", "runs"])
        for row in zip(results[0].x, med, lo, hi, strict=True):
            w.writerow([*(repr(float(x)) for x in row), len(results)])


def _axis_label(result: Sweep) -> str:
    return (f"{result.param} (x its trained value {result.nominal:g})" if result.scale
            else result.param)


def plot_run(result: Sweep, path: str | Path) -> None:
    """The mean return and a ± one std band against the values, the run's value marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, m, s = result.x, result.mean, result.std
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    ax.plot(x, m, color="C0", marker="o", ms=3, lw=1.6,
            label=f"mean over {result.returns.shape[1]} episodes")
    ax.fill_between(x, m - s, m + s, color="C0", alpha=0.2, lw=0, label="± one std")
    ax.axvline(1.0 if result.scale else result.nominal, color="grey", ls=":", lw=1,
               label="trained value")
    ax.set_xlabel(_axis_label(result))
    ax.set_ylabel("undiscounted return")
    ax.set_title(f"{result.env_id}: {result.run.name if result.run else ''}", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_runs(results: Sequence[Sweep], path: str | Path) -> None:
    """The median over runs of the mean return and its 5-95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, med, hi = band(results)
    first = results[0]
    x = first.x
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    ax.plot(x, med, color="C0", marker="o", ms=3, lw=1.6,
            label=f"median over {len(results)} runs")
    ax.fill_between(x, lo, hi, color="C0", alpha=0.2, lw=0, label="5-95 % over runs")
    if first.scale or len({r.nominal for r in results}) == 1:
        ax.axvline(1.0 if first.scale else first.nominal, color="grey", ls=":", lw=1,
                   label="trained value")
    ax.set_xlabel(_axis_label(first))
    ax.set_ylabel(f"mean return ({first.returns.shape[1]} episodes)")
    ax.set_title(f"{first.env_id}: {first.param}", fontsize=9)
    ax.legend(fontsize=7)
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
    runs = spec.get("run")
    runs = runs if isinstance(runs, list) else [runs]
    if not runs or any(r is None or r == "" for r in runs):
        raise ConfigError("invalid config: no run; allowed: run=<run dir> or run=[dirA,...]")
    if not isinstance(spec.get("param"), str):
        raise ConfigError(f"invalid config: param={spec.get('param')!r}; allowed: a parameter "
                          "name (CartPole: length, masspole, masscart, force_mag, gravity)")
    max_steps = spec.get("max_steps")
    return Options(
        runs=[Path(str(r)) for r in runs], param=spec["param"], values=_values(spec),
        scale=_bool("scale", spec.get("scale", False)),
        episodes=_int("episodes", spec.get("episodes", 100), 2),
        seed=_int("seed", spec.get("seed", 0), 0),
        deterministic=_bool("deterministic", spec.get("deterministic", True)),
        max_steps=None if max_steps is None else _int("max_steps", max_steps, 1),
        out=Path(str(spec.get("out", "."))), plot=_bool("plot", spec.get("plot", True)),
        threads=_int("threads", spec.get("threads", 1), 1), env=spec.get("env"))


def _check_runs(opts: Options) -> list[Prepared]:
    """Every run dir checked and loaded before any work; all of one env."""
    if opts.plot and importlib.util.find_spec("matplotlib") is None:
        raise ConfigError("invalid config: plot=true needs matplotlib (pip install -e "
                          "'.[plots]'); allowed: plot=false for the CSV alone")
    prepared = [prepare(r, opts.param, opts.values, opts.scale, opts.max_steps, opts.env)
                for r in opts.runs]
    envs = sorted({p.env.name for p in prepared})
    if len(envs) > 1:
        raise ConfigError(f"invalid config: the runs trained on different envs "
                          f"({', '.join(envs)}); allowed: runs of one env")
    for p in prepared:
        if not os.access(p.run, os.W_OK):
            raise ConfigError(f"invalid config: run={str(p.run)!r} is not writable")
    return prepared


def _report(result: Sweep) -> str:
    """A short table of one run's results."""
    head = f"{result.run}  ({result.env_id}, {result.param}, trained at {result.nominal:g})"
    rows = [f"  {result.param}={v:<10.6g} x{f:<6.3g} return {m:10.4g} ± {s:.3g}"
            for v, f, m, s in zip(result.values, result.factors, result.mean, result.std,
                                  strict=True)]
    return "\n".join([head, *rows])


def run(opts: Options) -> list[Sweep]:
    """Simulate and write every output of a checked command line."""
    torch.set_num_threads(opts.threads)
    prepared = _check_runs(opts)
    results = [sweep(p, opts.param, opts.scale, opts.episodes, opts.seed, opts.deterministic)
               for p in prepared]
    name = f"perturb_{opts.param}"
    for res in results:
        assert res.run is not None
        write_csv(res, res.run / f"{name}.csv")
        written = [res.run / f"{name}.csv"]
        if opts.plot:
            plot_run(res, res.run / f"{name}.png")
            written.append(res.run / f"{name}.png")
        print(_report(res))
        print(f"  wrote {', '.join(map(str, written))}")
    if len(results) > 1:
        opts.out.mkdir(parents=True, exist_ok=True)
        write_band_csv(results, opts.out / f"{name}.csv")
        if opts.plot:
            plot_runs(results, opts.out / f"{name}.png")
        print(f"median and 5-95 % over {len(results)} runs: {opts.out / name}.csv"
              + (f", {opts.out / name}.png" if opts.plot else ""))
    return results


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


__all__ = ["Options", "Prepared", "Sweep", "band", "check_values", "linspace", "load_grid",
           "main", "parameters", "parse", "perturb_run", "perturbed_returns", "plot_run",
           "plot_runs", "policy_actor", "prepare", "run", "sweep", "write_band_csv",
           "write_csv"]

if __name__ == "__main__":
    main()
