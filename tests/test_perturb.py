"""robust_ac.tools.perturb (and the sweep, grids and reports it runs): return under perturbed
physics, batched over values and episodes."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from robust_ac import load_policy
from robust_ac.actions import FrozenPolicy
from robust_ac.config import ConfigError
from robust_ac.envs.classic import CLASSIC, BatchedCartPole
from robust_ac.evaluation.grids import grid_axes, grids, linspace, load_grid
from robust_ac.evaluation.monte_carlo import MonteCarloEvaluator, nominal_returns
from robust_ac.evaluation.sweep import Sweep, parameters, perturb_run, perturbed_returns
from robust_ac.figures import is_png
from robust_ac.paths import CONFIG_DIR
from robust_ac.report import band, group_by_method, method_label
from robust_ac.tools.perturb import main, parse
from robust_ac.trainer import train

# R pinned: the tests name it, whatever the env family's default radius
TINY = ["env=cartpole", "R=0.15", "algo=robust_ac", "iterations=2", "algo.critic_steps=2",
        "algo.td_batch=8", "algo.pairs=8", "progress=false", "eval.episodes=4", "eval.rollouts=2",
        "eval.starts=4", "eval.candidates=4", "eval.max_steps=50"]

# a start state and an action schedule per env: one where every parameter matters
STARTS = {"CartPole-v1": [0.01, 0.1, 0.05, -0.1], "Acrobot-v1": [0.3, -0.2, 0.5, -0.5],
          "MountainCar-v0": [-0.8, 0.01], "Pendulum-v1": [1.0, 0.5]}


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _tiny_config() -> Any:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=TINY)


@pytest.fixture(scope="module")
def process_error(tmp_path_factory: pytest.TempPathFactory
                  ) -> Iterator[tuple[subprocess.Popen, Path]]:
    """``python -m robust_ac.tools.perturb`` on a run dir without a policy, started at once so
    that it runs while ``runs`` trains; and that run dir."""
    root = tmp_path_factory.mktemp("no_policy")
    (root / "run").mkdir()
    (root / "run" / "config.yaml").write_text(OmegaConf.to_yaml(_tiny_config(), resolve=True))
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.Popen([sys.executable, "-m", "robust_ac.tools.perturb", f"run={root / 'run'}",
                             "param=length", "values=[1]"], cwd=root, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    yield proc, root / "run"
    proc.communicate(timeout=120)  # reaped even where its test was not selected


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory,
         process_error: tuple[subprocess.Popen, Path]) -> dict[str, Path]:
    """A tiny trained CartPole run, a copy of it (a second run for the band) and broken
    run dirs."""
    root = tmp_path_factory.mktemp("perturb")
    out = {"s0": root / "run_s0", "s1": root / "run_s1", "no_policy": process_error[1],
           "taxi": root / "taxi", "gym": root / "gym"}
    train(_tiny_config(), out["s0"])
    shutil.copytree(out["s0"], out["s1"])
    shutil.copytree(out["s0"], out["gym"])  # as if trained with env=gym env.name=CartPole-v1
    cfg = OmegaConf.load(out["gym"] / "config.yaml")
    cfg.env.kind = "gym"
    (out["gym"] / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    out["taxi"].mkdir()
    (out["taxi"] / "config.yaml").write_text(yaml.safe_dump(
        {"env": {"kind": "toy_text", "name": "Taxi-v4", "params": {}}, "gamma": 0.9}))
    shutil.copy(out["s0"] / "policy.pt", out["taxi"] / "policy.pt")
    return out


def _actions(env_id: str, t: int, n: int) -> torch.Tensor:
    """The same action for every copy at step ``t``: alternating pushes / torques."""
    if env_id == "Pendulum-v1":
        return torch.full((n, 1), 1.5 if t % 4 < 2 else -1.0, dtype=torch.float64)
    return torch.full((n,), 0 if t % 4 < 2 else (2 if env_id != "CartPole-v1" else 1))


def _trajectory(env: Any, start: torch.Tensor, env_id: str, steps: int = 12) -> torch.Tensor:
    """The physical states (steps, B, d) from ``start`` under ``_actions``."""
    states, out = start, []
    for t in range(steps):
        tr = env.step(states, _actions(env_id, t, states.shape[0]))
        states = tr.final_states
        out.append(states[:, : env.STATE_DIM])
    return torch.stack(out)


@pytest.mark.parametrize("env_id, param", [(e, p) for e, cls in CLASSIC.items()
                                           for p in cls.PARAMS])
def test_every_parameter_changes_the_dynamics(env_id: str, param: str) -> None:
    """From one state under the same actions, the copy at 1.5x the nominal value moves
    differently; the nominal copy of the same batch is the plain env's, bit for bit."""
    cls: Any = CLASSIC[env_id]
    nominal = cls.DEFAULTS[param]
    per_copy = torch.tensor([nominal, 1.5 * nominal], dtype=torch.float64)
    batched = cls(max_episode_steps=None)
    plain = cls(max_episode_steps=None)
    scaled = cls(max_episode_steps=None, **{param: 1.5 * nominal})
    start = torch.tensor([[*STARTS[env_id], 0.0]] * 2, dtype=torch.float64)
    both = _trajectory(batched, batched.with_physics(start, **{param: per_copy}), env_id)
    assert torch.equal(both[:, 0], _trajectory(plain, start[:1], env_id)[:, 0])
    assert torch.equal(both[:, 1], _trajectory(scaled, start[:1], env_id)[:, 0])
    assert (both[:, 0] - both[:, 1]).abs().max() > 1e-6


def _balance(states: torch.Tensor) -> torch.Tensor:
    """A CartPole controller: push towards where the pole falls."""
    return (states[:, 2] + 0.5 * states[:, 3] > 0).long()


def _zero_torque(states: torch.Tensor) -> torch.Tensor:
    return torch.zeros(states.shape[0], 1, dtype=torch.float64)


@pytest.mark.parametrize("env_id, param, values, act, steps", [
    ("CartPole-v1", "force_mag", [0.5, 2.0, 10.0], _balance, 120),
    ("Pendulum-v1", "g", [5.0, 10.0, 20.0], _zero_torque, 200)], ids=["cartpole", "pendulum"])
def test_batched_values_equal_separate_envs(env_id: str, param: str, values: list[float],
                                            act: Any, steps: int) -> None:
    """Each row of the batch over values is ``nominal_returns`` at that value (same seed)."""
    cls: Any = CLASSIC[env_id]
    got = perturbed_returns(cls(), act, param, values, 6, steps,
                            torch.Generator().manual_seed(3))
    assert got.shape == (3, 6)
    for row, v in zip(got, values, strict=True):
        want = nominal_returns(cls(**{param: v}), act, 6, steps,
                               torch.Generator().manual_seed(3))
        assert torch.equal(row, want)
    assert len({tuple(r.tolist()) for r in got}) > 1  # the parameter matters here


def test_nominal_value_is_the_plain_evaluation(runs: dict[str, Path]) -> None:
    """deterministic=true: at the trained value, exactly ``nominal_returns`` of the greedy
    policy on the unperturbed env with the same seed; deterministic=false: within MC error."""
    run = runs["s0"]
    env = BatchedCartPole()
    frozen = FrozenPolicy(load_policy(run).policy, env)
    res = perturb_run(run, "length", [0.5, 1.0, 2.0], scale=True, episodes=50, seed=7)
    assert res.values.tolist() == [0.25, 0.5, 1.0] and res.nominal == 0.5
    greedy = nominal_returns(env, lambda s: frozen.probs(s).argmax(-1), 50, 500,
                             torch.Generator().manual_seed(7))
    assert np.array_equal(res.returns[1], greedy.numpy())

    gen = torch.Generator().manual_seed(8)
    plain = nominal_returns(env, lambda s: frozen.sample(s, gen), 200, 500, gen)
    noisy = perturb_run(run, "length", [0.5], episodes=200, seed=9, deterministic=False)
    se = math.sqrt(float(plain.var()) / 200 + float(noisy.returns.var(ddof=1)) / 200)
    assert abs(float(plain.mean()) - float(noisy.mean[0])) < 4 * se


def test_grids_include_both_ends_and_fit_their_env() -> None:
    assert linspace(0.5, 2.0, 16)[-1] == 2.0 and np.arange(0.5, 2.0, 0.1)[-1] < 2.0
    names = grids()
    assert "cartpole_length" in names and len(names) >= 14
    for name in names:
        grid = load_grid(name)
        if grid["env"] not in CLASSIC:  # MuJoCo: the literature's boxes, absolute values
            axes = grid_axes(grid, name)
            spec = grid.get("params") or {grid["param"]: grid["linspace"]}
            for key, values in axes.items():
                assert key in parameters(grid["env"]), name
                assert values[0] == spec[key][0] and values[-1] == spec[key][1], name
            assert not grid["scale"]
            continue
        assert grid["param"] in CLASSIC[grid["env"]].PARAMS, name
        values = parse(["run=x", f"grid={name}"]).values
        assert values[0] == 0.5 and values[-1] == 2.0 and 1.0 in values, name
    opts = parse(["run=[a,b]", "grid=cartpole_length", "values=[1,3]", "episodes=5"])
    assert opts.values == [1.0, 3.0] and opts.scale and opts.episodes == 5
    assert opts.runs == [Path("a"), Path("b")] and opts.deterministic
    assert not parse(["run=a", "param=length", "values=0.5,1"]).scale  # absolute by default
    with pytest.raises(ConfigError, match="linspace"):
        parse(["run=a", "param=length", "values=range(1,3)"])


def test_scale_is_relative_to_the_runs_own_value(runs: dict[str, Path],
                                                 tmp_path: Path) -> None:
    """A run trained at length 0.75 (env.params): factors multiply 0.75, and the other
    parameters keep the run's values."""
    run = tmp_path / "run"
    shutil.copytree(runs["s0"], run)
    cfg = OmegaConf.load(run / "config.yaml")
    cfg.env.params = {"length": 0.75, "masscart": 2.0}
    (run / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    res = perturb_run(run, "length", [1.0, 2.0], scale=True, episodes=4, max_steps=30)
    assert res.nominal == 0.75 and res.values.tolist() == [0.75, 1.5]
    assert res.factors.tolist() == [1.0, 2.0]
    frozen = FrozenPolicy(load_policy(run).policy, BatchedCartPole())
    want = nominal_returns(BatchedCartPole(length=0.75, masscart=2.0),
                           lambda s: frozen.probs(s).argmax(-1), 4, 30,
                           torch.Generator().manual_seed(0))
    assert np.array_equal(res.returns[0], want.numpy())


def _outputs(*dirs: Path) -> list[Path]:
    return sorted(p for d in dirs for p in d.glob("perturb_*"))


ERRORS = {  # what the one line says: the arguments after run=
    "not a parameter of CartPole-v1": ["param=mass", "values=[1]"],
    "must be a finite number > 0": ["param=masspole", "values=[0.1,-0.1]"],
    "(x 0.1 = -0.05)": ["grid=cartpole_masspole", "values=[1,-0.5]"],
    "holds no saved policy": ["param=length", "values=[1]"],
    "no physical parameters": ["param=length", "values=[1]"],
    "holds no config.yaml": ["param=length", "values=[1]"],
    "is not a key": ["param=length", "values=[1]", "episode=3"],
    "retrain with env=cartpole": ["param=length", "values=[1]"],
    "R=1.5; allowed: a number in [0, 1)": ["param=length", "values=[1]", "R=1.5"],
}


def _run_arg(case: str, runs: dict[str, Path], empty: Path) -> str:
    """The run= argument of an error case: the good run, with a broken one where it fails."""
    broken = {"holds no saved policy": runs["no_policy"], "no physical parameters": runs["taxi"],
              "holds no config.yaml": empty, "retrain with env=cartpole": runs["gym"]}.get(case)
    return f"run={runs['s0']}" if broken is None else f"run=[{runs['s0']},{broken}]"


@pytest.mark.parametrize("case", list(ERRORS))
def test_cli_errors_are_one_line_exit_2(case: str, runs: dict[str, Path], tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """In process (``main``): exit 2, one line on stderr, nothing written anywhere, not even
    for the good run listed first."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main([_run_arg(case, runs, tmp_path), *ERRORS[case]])
    out, err = capsys.readouterr()
    assert exit_info.value.code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robust-ac perturb: ") and case in lines[0]
    assert _outputs(runs["s0"], tmp_path) == []
    if case == "retrain with env=cartpole":  # says what to do, and nothing that contradicts it
        assert "CartPole-v1" in lines[0] and "classic-control run" not in lines[0]


def test_cli_process_error(process_error: tuple[subprocess.Popen, Path]) -> None:
    """``python -m robust_ac.tools.perturb`` itself: exit 2, one line, no traceback, nothing
    written (the other cases run in process above, through the same ``main``)."""
    proc, run_dir = process_error
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and out == "", err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "holds no saved policy" in lines[0] and "Traceback" not in err
    assert lines[0].startswith("robust-ac perturb: invalid config: run=")
    assert _outputs(run_dir, run_dir.parent) == []


def test_csv_and_png_are_written(runs: dict[str, Path], tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Two seeds of one method and a run of another: per run a CSV, JSON and PNG with the
    worst-case J per value; combined, one band per method (algo, train R)."""
    a, b = runs["s0"], runs["s1"]
    other = tmp_path / "ac_run"  # the same policy, labelled as another method
    shutil.copytree(a, other, ignore=shutil.ignore_patterns("perturb_*"))
    cfg = OmegaConf.load(other / "config.yaml")
    cfg.algo.name, cfg.algo.train_R = "ac", 0.0
    (other / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    main([f"run=[{a},{other},{b}]", "param=force_mag", "linspace=[5,20,4]", "episodes=4",
          f"out={tmp_path / 'combined'}"])
    out = capsys.readouterr().out
    assert "perturb_force_mag.png" in out and "worst-case J (R = 0.15)" in out
    assert "robust_ac, train R = 0.15 (2 seeds); ac, train R = 0 (1 seed)" in out
    for d in (a, b, other):
        with (d / "perturb_force_mag.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert [float(r["value"]) for r in rows] == [5.0, 10.0, 15.0, 20.0]
        assert [float(r["factor"]) for r in rows] == [0.5, 1.0, 1.5, 2.0]
        assert all(int(r["episodes"]) == 4 and float(r["std"]) >= 0 for r in rows)
        assert all(float(r["R"]) == 0.15 and float(r["worst_case_J_low"])
                   <= float(r["worst_case_J_high"]) and math.isfinite(float(r["worst_case_J"]))
                   for r in rows)
        assert is_png(d / "perturb_force_mag.png")
        record = json.loads((d / "perturb_force_mag.json").read_text())
        assert [p["worst_case_J"] for p in record["points"]] == [
            float(r["worst_case_J"]) for r in rows]
    with (tmp_path / "combined" / "perturb_force_mag.csv").open() as f:
        band = list(csv.DictReader(f))
    assert len(band) == 8 and all(float(r["p5"]) <= float(r["median"]) <= float(r["p95"])
                                  and float(r["J_p5"]) <= float(r["J_median"]) <= float(r["J_p95"])
                                  for r in band)
    assert [(r["algo"], float(r["train_R"]), r["runs"]) for r in band[::4]] == [
        ("robust_ac", 0.15, "2"), ("ac", 0.0, "1")]
    combined = json.loads((tmp_path / "combined" / "perturb_force_mag.json").read_text())
    assert [len(m["runs"]) for m in combined["methods"]] == [2, 1]
    assert is_png(tmp_path / "combined" / "perturb_force_mag.png")


def _sweep(algo: str, train_R: float, mean: float) -> Sweep:
    return Sweep("CartPole-v1", "length", 0.5, np.array([0.5, 1.0]),
                 np.full((2, 3), mean), algo=algo, train_R=train_R)


def test_runs_are_grouped_by_method() -> None:
    """Method = (algo, train R): seeds of one method share a band, in first-seen order; a
    median over everything would mix methods."""
    runs = [_sweep("robust_ac", 0.1, 10.0), _sweep("ac", 0.0, 1.0),
            _sweep("robust_ac", 0.1 + 1e-15, 30.0), _sweep("robust_ac", 0.2, 5.0),
            _sweep("ac", 0.0, 3.0)]
    groups = group_by_method(runs)
    assert list(groups) == [("robust_ac", 0.1), ("ac", 0.0), ("robust_ac", 0.2)]
    assert [len(g) for g in groups.values()] == [2, 2, 1]
    assert band(groups[("robust_ac", 0.1)])[1].tolist() == [20.0, 20.0]
    assert band(groups[("ac", 0.0)])[1].tolist() == [2.0, 2.0]
    assert method_label(("ac", 0.0), 2) == "ac, train R = 0 (2 seeds)"


def test_worst_case_at_the_trained_value_is_the_evaluators(runs: dict[str, Path]) -> None:
    """The worst-case J at the run's own value is ``MonteCarloEvaluator``'s with the run's
    eval settings and the same seed; R= overrides the run's R."""
    run = runs["s0"]
    res = perturb_run(run, "length", [1.0, 1.5], scale=True, episodes=4, seed=7,
                      worst_case=True)
    cfg = _tiny_config()
    env = BatchedCartPole()
    logged = MonteCarloEvaluator(env, cfg.R, episodes=4, rollouts=cfg.eval.rollouts,
                                 starts=cfg.eval.starts, candidates=cfg.eval.candidates,
                                 max_steps=cfg.eval.max_steps, level=cfg.eval.level, seed=7,
                                 tail=cfg.eval.tail)(load_policy(run).policy)
    assert res.R == cfg.R and res.J is not None and res.J_low is not None
    assert res.J[0] == logged["robust/worst_case_J"]
    assert res.J_low[0] == logged["robust/worst_case_J_low"]
    other = perturb_run(run, "length", [1.0], scale=True, episodes=4, seed=7,
                        worst_case=True, R=0.0)
    assert other.R == 0.0 and other.J is not None and other.J[0] != res.J[0]
    assert perturb_run(run, "length", [1.0], scale=True, episodes=4).J is None


def test_a_gaussian_policy_is_perturbed_too(tmp_path: Path) -> None:
    """A Pendulum run (Box actions): at the trained mass, exactly the greedy (clipped-mean)
    ``nominal_returns``; at another mass, other returns."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[*TINY[1:], "env=pendulum", "algo=ac",
                                           "algo.vine_horizon=2"])
    train(cfg, tmp_path)
    env = CLASSIC["Pendulum-v1"]()
    frozen = FrozenPolicy(load_policy(tmp_path).policy, env)
    res = perturb_run(tmp_path, "m", [1.0, 2.0], scale=True, episodes=20, seed=3)
    greedy = nominal_returns(env, frozen.greedy, 20, 200, torch.Generator().manual_seed(3))
    assert np.array_equal(res.returns[0], greedy.numpy())
    assert not np.array_equal(res.returns[1], res.returns[0])


def test_2d_grids_default_to_returns_only_and_progress_is_a_key() -> None:
    """A 2-D grid computes the worst-case J per point only on request; one parameter keeps
    it by default; progress=false is a key like train.py's."""
    assert parse(["run=a", "grid=hopper_friction_mass"]).worst_case is False
    assert parse(["run=a", "grid=hopper_friction_mass", "worst_case=true"]).worst_case is True
    assert parse(["run=a", "grid=hopper_torsomass"]).worst_case is True
    one = parse(["run=a", "param=length", "values=[1]"])
    assert one.worst_case is True and one.progress is True
    assert not parse(["run=a", "param=length", "values=[1]", "worst_case=false"]).worst_case
    assert not parse(["run=a", "param=length", "values=[1]", "progress=false"]).progress
    with pytest.raises(ConfigError, match="progress") as err:
        parse(["run=a", "param=length", "values=[1]", "progress=3"])
    assert "\n" not in str(err.value)


def test_progress_bars_on_stderr_and_progress_false(runs: dict[str, Path],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """A bar per stage on stderr (the returns' copy-steps, the worst-case J's values), each
    run to 100 %; ``progress=false``: nothing on stderr; stdout the same either way."""
    args = [f"run={runs['s0']}", "param=length", "values=[0.5,1.0]", "episodes=3",
            "plot=false"]
    main(args)
    out, err = capsys.readouterr()
    assert "returns, 2 point(s) x 3 episodes" in err and "copy-step" in err
    assert "worst-case J at R = " in err and "2/2" in err and "100%" in err
    main([*args, "progress=false"])
    quiet_out, quiet_err = capsys.readouterr()
    assert quiet_err == "" and quiet_out == out
