"""The Hydra trainer: configs compose, the entry point writes a complete run dir, seeds repeat."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from robust_ac import TabularMDP, robust_objective
from robust_ac.build import validate
from robust_ac.config import AlgoConfig, ConfigError, EnvConfig, ModelConfig
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

ROOT = Path(__file__).resolve().parents[1]


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (ROOT / "configs" / group).glob("*.yaml"))


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("group", ["env", "algo", "model"])
def test_every_config_composes_against_its_schema(group: str) -> None:
    schema = {"env": EnvConfig, "algo": AlgoConfig, "model": ModelConfig}[group]
    assert options(group), f"no configs in configs/{group}"
    for name in options(group):
        extra = {("env", "gym"): ["env.name=CartPole-v1"],
                 ("env", "gym_box"): ["env.name=Pendulum-v1"],
                 ("algo", "sac"): ["env=pendulum"],  # Box actions only
                 ("algo", "robust_sac"): ["env=pendulum"]}.get((group, name), [])
        cfg = validate(compose_cfg(f"{group}={name}", *extra))
        node = OmegaConf.to_object(cfg[group])
        assert isinstance(node, schema), (group, name, type(node))


def test_experiment_configs_compose() -> None:
    for name in options("experiment"):
        validate(compose_cfg(f"+experiment={name}"))


def test_mistyped_key_and_wrong_type_are_rejected() -> None:
    with pytest.raises(ConfigCompositionException):  # Hydra: not a key, without the +
        compose_cfg("algo=rpg", "algo.lrr=0.1")
    for overrides in (["algo=rpg", "+algo.lrr=0.1"], ["R=abc"], ["env.n_states=many"],
                      ["+foo=1"], ["+env.foo=1"], ["env=taxi", "+env.n_states=7"],
                      ["algo=rpg", "algo.name=robust_ac"]):
        with pytest.raises(ConfigError):
            validate(compose_cfg(*overrides))


def test_algorithms_state_what_they_train_against() -> None:
    assert compose_cfg("algo=rpg", "R=0.2").algo.train_R == 0.2
    assert compose_cfg("algo=pg", "R=0.2").algo.train_R == 0.0
    srpg = compose_cfg("algo=srpg", "R=0.2", "sigma=10")
    assert (srpg.algo.train_R, srpg.algo.train_sigma) == (0.2, 10.0)


def test_same_seed_same_metrics(tmp_path: Path) -> None:
    cfg = compose_cfg("algo=rpg", "model=softmax", "iterations=30", "progress=false",
                      "env.reward=random")
    a = train(cfg, tmp_path / "a")
    b = train(cfg, tmp_path / "b")
    for key in ("worst_case_J", "nominal_J", "normalized_score"):
        assert a[key] == b[key]
    rows = [list(csv.DictReader((tmp_path / d / "metrics.csv").open())) for d in "ab"]
    drop = {"charts/iterations_per_s"}
    assert [{k: v for k, v in r.items() if k not in drop} for r in rows[0]] == \
           [{k: v for k, v in r.items() if k not in drop} for r in rows[1]]


def test_rpg_improves_and_summary_is_exact(tmp_path: Path) -> None:
    cfg = compose_cfg("algo=rpg", "iterations=200", "progress=false", "env.reward=random",
                      "R=0.2")
    s = train(cfg, tmp_path)
    assert s["normalized_score"] > 0.99
    data = np.load(tmp_path / "mdp.npz")
    mdp = TabularMDP(data["P"], data["r"], float(data["gamma"]), data["rho"])
    policy = np.load(tmp_path / "policy.npy")
    J = float(robust_objective(mdp, policy, 0.2))  # independent re-evaluation from the files
    assert abs(J - s["worst_case_J"]) < 1e-12
    assert s["worst_case_J"] <= s["J_star"] + 1e-9


def test_entry_point_smoke_run_writes_the_run_dir(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "train.py", "algo=rpg", "iterations=7", "log_every=2", "R=0.1",
         "progress=false", f"hydra.run.dir={run_dir}"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for name in ("config.yaml", "metrics.csv", "summary.json", "checkpoint.pt", "policy.npy",
                 "mdp.npz"):
        assert (run_dir / name).exists(), name
    assert list((run_dir / "tb").glob("events.out.tfevents.*"))
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in ("worst_case_J", "nominal_J", "J_star", "normalized_score", "iterations",
                "wall_s"):
        assert key in summary
    assert summary["iterations"] == 7
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [0, 2, 4, 6, 7]
    assert np.load(run_dir / "policy.npy").shape == (12, 6)


def test_multirun_sweeps_every_combination(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "train.py", "-m", "algo=rpg,pg", "R=0,0.1", "seed=0,1",
         "iterations=3", "progress=false", f"hydra.sweep.dir={tmp_path}"],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summaries = [json.loads(p.read_text()) for p in tmp_path.glob("*/summary.json")]
    assert sorted((s["algo"], s["R"], s["seed"]) for s in summaries) == sorted(
        (a, R, s) for a in ("rpg", "pg") for R in (0.0, 0.1) for s in (0, 1))


def test_eval_every_evaluates_on_its_steps_and_at_the_end(tmp_path: Path) -> None:
    cfg = compose_cfg("algo=rpg", "iterations=45", "log_every=5", "eval.every=20",
                      "progress=false")
    s = train(cfg, tmp_path)
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert [int(r["iteration"]) for r in rows] == list(range(0, 46, 5))
    evaluated = [int(r["iteration"]) for r in rows if r["robust/worst_case_J"]]
    assert evaluated == [0, 20, 40, 45]
    assert float(rows[-1]["robust/worst_case_J"]) == s["worst_case_J"]


def test_summary_splits_the_time_into_setup_training_and_evaluation(tmp_path: Path) -> None:
    from robust_ac.tools.summary import summary_block

    summary = train(compose_cfg("algo=rpg", "progress=false", "iterations=4"), tmp_path)
    parts = [summary[k] for k in ("time_setup_s", "time_train_s", "time_eval_s")]
    assert all(p >= 0 for p in parts) and parts[0] > 0 and parts[2] > 0
    assert sum(parts) == pytest.approx(summary["elapsed_s"], rel=1e-6)
    block = summary_block("run finished", tmp_path, {**summary, "greedy_return_mean": 9.5,
                                                     "nominal_return_mean": 8.25})
    assert "  time split " in block and "set-up " in block and "evaluation " in block
    assert "greedy_return_mean" in block and "9.5" in block and "8.25" in block


@pytest.mark.parametrize(("overrides", "warns"), [
    (["env=cartpole", "R=0.15"], "6.31 steps, 79x shorter than CartPole-v1's 500-step"),
    (["env=hopper", "R=0.05"], "16.8 steps, 60x shorter than Hopper-v5's 1000-step"),
    (["env=cartpole"], None), (["env=hopper"], None),  # the family default R = 0.01: 50 steps
    (["env=cartpole", "R=0.15", "env.max_episode_steps=100"], None),  # 16x: under 20x
    (["env=garnet"], None), (["env=taxi"], None),  # exact evaluation: no time limit
])
def test_a_horizon_far_below_the_episodes_is_one_warning(overrides: list[str],
                                                         warns: str | None) -> None:
    from robust_ac.tools.launch import horizon_warning

    line = horizon_warning(compose_cfg(*overrides))
    if warns is None:
        assert line is None
    else:
        assert line is not None and line.startswith("warning: R=") and warns in line
        assert "\n" not in line and "docs/guides/choosing_R.md" in line


@pytest.mark.parametrize(("env", "R"), [
    ("garnet", 0.15), ("taxi", 0.15), ("cliffwalking", 0.15), ("frozenlake", 0.15),
    ("npz", 0.15), ("cartpole", 0.01), ("acrobot", 0.01), ("mountaincar", 0.01),
    ("pendulum", 0.01), ("hopper", 0.01), ("walker2d", 0.01), ("halfcheetah", 0.01),
    ("inverted_pendulum", 0.01)])
def test_the_default_R_is_the_env_familys(env: str, R: float) -> None:
    assert compose_cfg(f"env={env}").R == R
    assert compose_cfg(f"env={env}", "R=0.15").R == 0.15  # the command line wins
    for name in ("gym", "gym_box"):
        assert compose_cfg(f"env={name}", "env.name=CartPole-v1").R == 0.01


def test_the_cli_prints_the_horizon_warning_once(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "env=cartpole", "R=0.15",
                           "iterations=1", "progress=false", f"hydra.run.dir={tmp_path / 'r'}"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("warning:")]
    assert len(lines) == 1 and "79x shorter than CartPole-v1" in lines[0], proc.stderr


def test_a_monte_carlo_evaluation_costs_at_most_the_training_so_far() -> None:
    from robust_ac.build import EVAL_FLOOR, build

    evaluator = build(validate(compose_cfg("env=cartpole", "R=0.15"))).evaluator
    full = {"starts": 256, "candidates": 256, "episodes": 100, "memory": 1024}
    assert evaluator.rollout_horizon() == 81  # (0.99 * 0.85)^81 <= 1e-6 < (0.99 * 0.85)^80
    assert evaluator.plan(None, 1024) == full  # the algorithm counts no env steps
    assert evaluator.plan(10**9, 1024) == full  # a long run: eval.* as configured
    assert evaluator.plan(0, 1024) == EVAL_FLOOR  # nothing trained yet: the floors
    plan = evaluator.plan(200_000, 1024)  # the plan (1536 rows x 16 x 81 + 2 x 100 x 500)
    factor = 200_000 / (1536 * 16 * 81 + 2 * 100 * 500)  # is thinned by one factor
    assert plan == {k: max(EVAL_FLOOR[k], round(factor * v)) for k, v in full.items()}
    rows = plan["starts"] + plan["candidates"] + plan["memory"]
    assert rows * 16 * 81 + 2 * plan["episodes"] * 500 <= 200_000 * 1.01
