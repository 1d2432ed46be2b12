"""Return and worst-case J under perturbed physics: ``python -m robust_ac.tools.perturb run=<dir>``.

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

Start states, the greedy/sampled action and how the numbers relate to the training run's
own evaluation: ``robust_ac.evaluation.sweep``.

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
    worst_case=null                   true: also the Monte-Carlo worst-case J at every value or
                                      point; false: the returns alone; null (the default): true
                                      for one parameter, false for a 2-D grid (the J costs a
                                      separate Monte-Carlo evaluation per point: ~45 s per point
                                      on Hopper, 121 points)
    R=null                            the radius of the worst-case J; null: each run's R
    out=.                             where the combined outputs of several runs go
    plot=true  threads=1
    progress=true                     a progress bar (tqdm, on stderr) per stage: the returns'
                                      copy-steps (its ETA: every episode to the time limit, an
                                      upper bound), the worst-case J's points; false: none

A 2-D grid (``params:`` in the grid file, e.g. ``hopper_friction_mass``: M2TD3's world
friction × torso mass) evaluates every point's returns as one batch of copies and, only with
``worst_case=true``, the worst-case J at every point (one Monte-Carlo evaluation per point).
It writes into each run dir ``perturb_<a>_<b>.csv`` (one row per point: both values, the mean
and std of the return, the worst-case J where computed), ``perturb_<a>_<b>.json`` (the
points, the nominal values, and the grid's average and worst case: the mean over points of
each point's mean return, the lowest one and where) and ``perturb_<a>_<b>.png`` (heat maps
titled with the env, the method, R and R-contamination; the nominal point marked ``x``, or
the title says it lies outside the grid), and prints the table. Every stage shows a tqdm bar
on stderr (the returns in copy-steps, the worst-case J per point) once every check passed.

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

The sweep is ``robust_ac.evaluation.sweep``'s, the grids ``robust_ac.evaluation.grids``', the
outputs ``robust_ac.report``'s and ``robust_ac.figures``'; this module parses and checks the
command line, runs it and prints (also ``robust-ac-perturb``).

    python -m robust_ac.tools.perturb run=outputs/.../run param=length values=[0.25,0.5,1.0]
    python -m robust_ac.tools.perturb run=[runs/s0,runs/s1,runs/s2] grid=cartpole_length out=plots
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from robust_ac.config import ConfigError, check
from robust_ac.curves import grid_title
from robust_ac.evaluation import perturbed
from robust_ac.evaluation.grids import grid_axes, grids, is_number, load_grid, values_of
from robust_ac.evaluation.sweep import Prepared, prepare, sweep, sweep_grid
from robust_ac.figures import plot_grid, plot_run, plot_runs
from robust_ac.report import (
    grid_record,
    grid_table,
    group_by_method,
    method_label,
    sweep_table,
    write_band_csv,
    write_band_json,
    write_csv,
    write_grid,
    write_json,
)
from robust_ac.run_dir import Method

PROG = "robust-ac perturb"
KEYS = ("run", "param", "values", "linspace", "grid", "scale", "episodes", "seed",
        "deterministic", "max_steps", "worst_case", "R", "out", "plot", "threads", "progress")


# ---------------------------------------------------------------------------- options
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
    progress: bool = True  # a tqdm bar per stage on stderr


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
    check(isinstance(v, bool), key, v, "true | false")
    return bool(v)


def _int(key: str, v: Any, low: int) -> int:
    check(isinstance(v, int) and not isinstance(v, bool) and v >= low, key, v,
          f"an int >= {low}")
    return int(v)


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
    two_d = axes is not None and len(axes) == 2
    worst_case = spec.get("worst_case")
    worst_case = not two_d if worst_case is None else _bool("worst_case", worst_case)
    if R is not None:
        check(is_number(R) and 0.0 <= R < 1.0, "R", R, "a number in [0, 1) or null "
              "(each run's R)")
    return Options(
        runs=[Path(str(r)) for r in runs], param=spec["param"], values=values_of(spec),
        scale=_bool("scale", spec.get("scale", False)),
        episodes=_int("episodes", spec.get("episodes", 100), 2),
        seed=_int("seed", spec.get("seed", 0), 0),
        deterministic=_bool("deterministic", spec.get("deterministic", True)),
        max_steps=None if max_steps is None else _int("max_steps", max_steps, 1),
        out=Path(str(spec.get("out", "."))), plot=_bool("plot", spec.get("plot", True)),
        threads=_int("threads", spec.get("threads", 1), 1), env=spec.get("env"),
        worst_case=worst_case, R=None if R is None else float(R), axes=axes,
        progress=_bool("progress", spec.get("progress", True)))


# ---------------------------------------------------------------------------- running
def check_runs(opts: Options) -> list[Prepared]:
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


class Bar:
    """``perturbed.Progress`` as one tqdm bar per stage on stderr (as the trainer's bar:
    ``progress=false`` turns it off); ``prefix`` names the run."""

    def __init__(self, enabled: bool, prefix: str = "") -> None:
        self.enabled, self.prefix = enabled, prefix
        self.bar: Any = None

    def start(self, desc: str, total: int, unit: str) -> None:
        from tqdm import tqdm

        self.finish()
        self.bar = tqdm(total=total, desc=f"{self.prefix}{desc}", unit=unit,
                        unit_scale=total >= 10_000,
                        disable=not self.enabled, dynamic_ncols=True, file=sys.stderr)

    def update(self, n: int = 1, live: int | None = None) -> None:
        if self.bar is not None:
            if live is not None:
                self.bar.set_postfix(live=live, refresh=False)
            self.bar.update(n)

    def finish(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _bar(opts: Options, p: Prepared, several: bool) -> Bar:
    return Bar(opts.progress, f"{p.run.name}: " if several else "")


def run(opts: Options) -> list[Any]:
    """Simulate and write every output of a checked command line."""
    torch.set_num_threads(opts.threads)
    prepared = check_runs(opts)
    if opts.axes is not None and len(opts.axes) == 2:
        return [run_grid(p, opts, _bar(opts, p, len(prepared) > 1)) for p in prepared]
    results = [sweep(p, opts.param, opts.scale, opts.episodes, opts.seed, opts.deterministic,
                     _bar(opts, p, len(prepared) > 1)) for p in prepared]
    name = f"perturb_{opts.param}"
    for res in results:
        assert res.run is not None
        write_csv(res, res.run / f"{name}.csv")
        write_json(res, res.run / f"{name}.json")
        written = [res.run / f"{name}.csv", res.run / f"{name}.json"]
        if opts.plot:
            plot_run(res, res.run / f"{name}.png")
            written.append(res.run / f"{name}.png")
        print(sweep_table(res))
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


def run_grid(prepared: Prepared, opts: Options,
             progress: perturbed.Progress | None = None) -> perturbed.GridResult:
    """A run's returns (and, where asked, worst-case J) at every point of a 2-D grid, written
    to ``perturb_<a>_<b>.csv`` (one row per point), ``.json`` (the points, the grid's average
    and worst case) and ``.png`` (heat maps), and printed."""
    assert opts.axes is not None
    res = sweep_grid(prepared, opts.axes, opts.episodes, opts.seed, opts.deterministic,
                     progress)
    mode = "greedy" if opts.deterministic else "sampled"
    stem = prepared.run / ("perturb_" + "_".join(opts.axes))
    record = grid_record(res, prepared, opts.axes, opts.episodes, mode)
    written = write_grid(res, record, stem)
    if opts.plot:
        rc = prepared.config
        method = Method(rc.algo, rc.train_R) if rc is not None else Method("?", math.nan)
        R = prepared.R if prepared.R is not None else rc.R if rc is not None else None
        plot_grid(res, mode, stem.with_suffix(".png"),
                  grid_title(record["env"], method.label, R, record["nominal"], opts.axes),
                  record["nominal"])
        written.append(stem.with_suffix(".png"))
    print(grid_table(res, mode, record))
    print(f"  wrote {', '.join(map(str, written))}")
    return res


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point; a failure is one line on stderr and exit status 2."""
    args = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in args):
        print(f"usage: python -m robust_ac.tools.perturb key=value ...\n\n{__doc__ or ''}\n"
              f"grids: {', '.join(grids())}")
        return
    try:
        flags = [a for a in args if a.startswith("-")]
        if flags:
            raise ConfigError(f"unknown option {flags[0]}; usage: python -m "
                              "robust_ac.tools.perturb key=value ... (--help for more)")
        run(parse(args))
    except (ConfigError, OSError) as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        line = " ".join(str(err).split())
        print(f"{PROG}: {line}", file=sys.stderr, flush=True)
        sys.exit(2)


__all__ = ["KEYS", "PROG", "Bar", "Options", "check_runs", "main", "parse",
           "parse_overrides", "run", "run_grid"]

if __name__ == "__main__":
    main()
