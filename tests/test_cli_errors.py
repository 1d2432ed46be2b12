"""Bad input gets a clear error before any work.

Range checks are unit-tested through ``robust_ac.config.validate`` on configs composed
exactly as ``python train.py <overrides>`` composes them; a handful of real ``python
train.py`` runs (started together) check the exit status, the one-line message, the absence
of a traceback and that no half-written run directory is left behind.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import RunGroups
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from robust_ac.algos import ALGORITHMS
from robust_ac.build import validate
from robust_ac.config import ConfigError
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import load_run_config, train

REPO = Path(__file__).resolve().parents[1]
CliRuns = Mapping[str, tuple[Path, "subprocess.CompletedProcess[str]"]]


def compose_cfg(*overrides: str) -> DictConfig:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


# (overrides, key, value as printed, a piece of the allowed range)
INVALID: list[tuple[list[str], str, str, str]] = [
    (["R=1.0"], "R", "1.0", "[0, 1)"),
    (["R=-0.1"], "R", "-0.1", "[0, 1)"),
    (["R=nan"], "R", "nan", "[0, 1)"),
    (["gamma=1"], "gamma", "1.0", "[0, 1)"),
    (["gamma=-0.5"], "gamma", "-0.5", "[0, 1)"),
    (["sigma=0"], "sigma", "0.0", "> 0, or inf"),
    (["sigma=-2"], "sigma", "-2.0", "> 0, or inf"),
    (["sigma=nan"], "sigma", "nan", "> 0, or inf"),
    (["seed=-1"], "seed", "-1", "[0, 2**32)"),
    (["seed=4294967296"], "seed", "4294967296", "[0, 2**32)"),
    (["iterations=0"], "iterations", "0", "positive integer"),
    (["log_every=0"], "log_every", "0", "positive"),
    (["checkpoint_every=-1"], "checkpoint_every", "-1", ">= 0"),
    (["threads=0"], "threads", "0", "positive"),
    (["device=tpu"], "device", "'tpu'", "cpu or cuda"),
    (["algo.name=nope"], "algo.name", "'nope'", "one of"),
    (["algo.train_R=1.2"], "algo.train_R", "1.2", "[0, 1)"),
    (["algo=srpg", "algo.train_sigma=-1"], "algo.train_sigma", "-1.0", "> 0, or inf"),
    (["algo.iterations=0"], "algo.iterations", "0", "positive"),
    (["algo.lr=0"], "algo.lr", "0.0", "positive"),
    (["algo.lr=inf"], "algo.lr", "inf", "positive"),
    (["algo.schedule=cosine"], "algo.schedule", "'cosine'", "robbins_monro"),
    (["algo.rm_exponent=0.5"], "algo.rm_exponent", "0.5", "(1/2, 1]"),
    (["algo.rm_exponent=1.5"], "algo.rm_exponent", "1.5", "(1/2, 1]"),
    (["algo.mu=pi"], "algo.mu", "'pi'", "uniform or rho"),
    (["algo=robust_ac", "algo.actor_lr=0"], "algo.actor_lr", "0.0", "positive"),
    (["algo=robust_ac", "algo.critic_lr=-1"], "algo.critic_lr", "-1.0", "positive"),
    (["algo=robust_ac", "algo.critic_steps=0"], "algo.critic_steps", "0", "positive"),
    (["algo=robust_ac", "algo.td_batch=0"], "algo.td_batch", "0", "positive"),
    (["algo=robust_ac", "algo.pairs=-4"], "algo.pairs", "-4", "positive"),
    (["algo=robust_ac", "algo.max_horizon=0"], "algo.max_horizon", "0", "positive"),
    (["algo=robust_ac", "algo.optimizer=rmsprop"], "algo.optimizer", "'rmsprop'", "sgd or adam"),
    (["algo=robust_ac", "algo.worst_over=some"], "algo.worst_over", "'some'", "batch or memory"),
    (["algo=robust_ac", "algo.td_restart=1.5"], "algo.td_restart", "1.5", "[0, 1]"),
    (["algo=robust_ac", "algo.critic_optimizer=rmsprop"], "algo.critic_optimizer",
     "'rmsprop'", "null, sgd or adam"),
    (["algo=robust_ac", "algo.mu=nowhere"], "algo.mu", "'nowhere'", "uniform or rho"),
    (["model.policy=cnn"], "model.policy", "'cnn'", "direct, softmax or mlp"),
    (["model.critic=gp"], "model.critic", "'gp'", "tabular or mlp"),
    (["model.policy_hidden=[0]"], "model.policy_hidden", "[0]", "positive layer sizes"),
    (["model.critic_hidden=[20,-1]"], "model.critic_hidden", "[20, -1]", "positive layer"),
    (["model.activation=gelu"], "model.activation", "'gelu'", "tanh, relu"),
    (["env.n_states=0"], "env.n_states", "0", "positive"),
    (["env.n_actions=0"], "env.n_actions", "0", "positive"),
    (["env.n_actions=1"], "env.n_actions", "1", "at least 2"),
    (["env.branching=0"], "env.branching", "0", "1..12"),
    (["env.branching=13"], "env.branching", "13", "1..12"),
    (["env.reward=sparse"], "env.reward", "'sparse'", "paper or random"),
    (["env.seed=-1"], "env.seed", "-1", "[0, 2**32)"),
    (["env=taxi", "env.name=NoSuchEnv-v0"], "env.name", "'NoSuchEnv-v0'", "toy-text"),
    (["R=abc"], "R", "'abc'", "a number"),
    (["env.n_states=many"], "env.n_states", "'many'", "an integer"),
]


@pytest.mark.parametrize(("overrides", "key", "value", "allowed"), INVALID,
                         ids=[" ".join(case[0]) for case in INVALID])
def test_validate_names_key_value_and_range(overrides: list[str], key: str, value: str,
                                            allowed: str) -> None:
    if not any(o.startswith("algo=") for o in overrides):
        overrides = ["algo=rpg", *overrides]
    algo = next(o.split("=", 1)[1] for o in overrides if o.startswith("algo="))
    if algo not in ALGORITHMS:
        pytest.skip(f"algorithm {algo} is not registered")
    with pytest.raises(ConfigError) as info:
        validate(compose_cfg(*overrides))
    message = str(info.value)
    assert message.startswith(f"invalid config: {key}={value};"), message
    assert "allowed:" in message and allowed in message, message
    assert "\n" not in message


def _group_files(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONFIG_DIR) / group).glob("*.yaml"))


@pytest.mark.parametrize("algo", _group_files("algo"))
def test_every_algo_file_is_valid(algo: str) -> None:
    box_only = algo in ("sac", "robust_sac")  # Box actions: not on the default env (garnet)
    validate(compose_cfg(f"algo={algo}", *(["env=pendulum"] if box_only else [])))


@pytest.mark.parametrize("env", [e for e in _group_files("env") if e not in ("gym", "gym_box")])
@pytest.mark.parametrize("model", _group_files("model"))
def test_every_env_and_model_file_is_valid(env: str, model: str) -> None:
    validate(compose_cfg("algo=rpg", f"env={env}", f"model={model}"))


def test_a_saved_config_that_fits_no_schema_is_a_config_error(tmp_path: Path) -> None:
    saved = OmegaConf.to_container(compose_cfg("algo=rpg"), resolve=True)
    assert isinstance(saved, dict)
    saved["algo"]["learning_rate"] = 0.1  # written by some other version
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(ConfigError, match="resume="):
        load_run_config(tmp_path)


@pytest.mark.parametrize(("overrides", "match"), [
    (["env=taxi", "env.name=CartPole-v1"],
     r"env.name='CartPole-v1'.*does not expose a tabular model"),
    (["env=frozenlake", "+env.kwargs.bogus=1"], r"env.kwargs=\{'bogus': 1\}.*bogus"),
])
def test_envs_gymnasium_rejects_are_config_errors(tmp_path: Path, overrides: list[str],
                                                  match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        train(compose_cfg("algo=rpg", "progress=false", *overrides), tmp_path / "run")


def test_saved_configs_load_with_their_algorithm_schema(tmp_path: Path) -> None:
    for algo in ("rpg", "robust_ac"):
        cfg = compose_cfg(f"algo={algo}")
        (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
        loaded = load_run_config(tmp_path)
        assert OmegaConf.to_container(loaded) == OmegaConf.to_container(validate(cfg),
                                                                        resolve=True)
        with pytest.raises(Exception, match="lrr"):  # still typed: no new keys
            loaded.algo.lrr = 1


# ----------------------------------------------------------------------------------------
# the real entry point
# ----------------------------------------------------------------------------------------

CASES: dict[str, tuple[list[str], dict[str, str]]] = {
    "out_of_range": (["algo=rpg", "R=1.5"], {}),
    "mistyped_key": (["algo=rpg", "algo.lrr=1"], {}),
    "wrong_type": (["algo=rpg", "R=abc"], {}),
    "no_run_to_resume": (["algo=rpg", "resume=no/such/run"], {}),
    "full_error": (["algo=rpg", "R=1.5"], {"HYDRA_FULL_ERROR": "1"}),
    # keys that would do nothing, and names that are not choices
    "plus_algo_key": (["algo=rpg", "+algo.lrr=1"], {}),
    "plus_top_key": (["algo=rpg", "+foo=1"], {}),
    "plus_env_key": (["algo=rpg", "+env.foo=1"], {}),
    "garnet_key_on_taxi": (["algo=rpg", "env=taxi", "env.n_states=7"], {}),
    "schema_name": (["algo=rpg_schema"], {}),  # any unknown name: the same path
}


# the cases only slow tests read: refusals that ``validate`` words (checked in-process by
# test_validate_words_the_refusals_of_unknown_keys); the fast ones take each path of the CLI
SLOW_CASES = ("wrong_type", "plus_algo_key", "plus_top_key", "plus_env_key")


@pytest.fixture(scope="module")
def cli(tmp_path_factory: pytest.TempPathFactory) -> CliRuns:
    """Every case, run when a test first reads it: the slow cases together, the others
    together."""
    base = tmp_path_factory.mktemp("cli_errors")

    def run(name: str) -> tuple[Path, subprocess.CompletedProcess[str]]:
        overrides, extra = CASES[name]
        run_dir = base / name / "run"
        env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
        proc = subprocess.run(
            [sys.executable, str(REPO / "train.py"), *overrides, "progress=false",
             f"hydra.run.dir={run_dir}"],
            cwd=base, env={**env, **extra}, capture_output=True, text=True, timeout=300,
            check=False)
        return run_dir, proc

    return RunGroups({name: functools.partial(run, name) for name in CASES}, [SLOW_CASES])


def _no_result_left(run_dir: Path) -> None:
    assert not (run_dir / "summary.json").exists()
    assert not (run_dir / "metrics.csv").exists()
    assert not run_dir.exists(), f"{run_dir} was left behind: {list(run_dir.iterdir())}"


ONE_LINE: dict[str, str] = {
    "out_of_range": "error: invalid config: R=1.5; allowed: a number in [0, 1)",
    "no_run_to_resume": "error: invalid config: resume=",
}


@pytest.mark.parametrize("name", sorted(ONE_LINE))
def test_invalid_value_exits_2_with_one_line(
        cli: CliRuns, name: str) -> None:
    run_dir, proc = cli[name]
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(ONE_LINE[name]), proc.stderr
    assert "allowed:" in lines[0]
    _no_result_left(run_dir)


SHORT: dict[str, list[str]] = {
    "mistyped_key": ["algo.lrr is not a key of algo.name='rpg'", "allowed: the keys of"],
    "wrong_type": ["R='abc'", "allowed: a number"],
    "plus_algo_key": ["algo.lrr is not a key of algo.name='rpg'", "lr"],
    "plus_top_key": ["foo is not a key of the top level", "allowed: env, algo"],
    "plus_env_key": ["env.foo is not a key of env=garnet", "only under env.kwargs"],
    "garnet_key_on_taxi": ["env.n_states is not a key of env=", "only under env.kwargs"],
    "schema_name": ["invalid config: algo='rpg_schema'; allowed: ",
                    "robust_ac, robust_ppo, robust_sac, rpg"],
}


@pytest.mark.parametrize(("name", "expected"), [
    pytest.param(name, expected, marks=[pytest.mark.slow] if name in SLOW_CASES else [])
    for name, expected in SHORT.items()])
def test_hydra_errors_are_short(cli: CliRuns,
                                name: str, expected: list[str]) -> None:
    run_dir, proc = cli[name]
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    for piece in expected:
        assert piece in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("error: ")
    _no_result_left(run_dir)


@pytest.mark.parametrize("name", [name for name in SHORT if name in SLOW_CASES])
def test_validate_words_the_refusals_of_unknown_keys(name: str) -> None:
    """The slow cases' words, in-process: ``validate`` raises the ConfigError whose message
    the CLI prints as its one line (the fast cases check that path through train.py)."""
    with pytest.raises(ConfigError) as info:
        validate(compose_cfg(*CASES[name][0]))
    message = f"error: {info.value}"
    assert len(message.strip().splitlines()) == 1, message
    for piece in SHORT[name]:
        assert piece in message, message


def test_hydra_full_error_shows_the_traceback(
        cli: CliRuns) -> None:
    run_dir, proc = cli["full_error"]
    assert proc.returncode != 0
    assert "Traceback" in proc.stderr and "ConfigError" in proc.stderr
    _no_result_left(run_dir)


def test_cases_are_all_checked() -> None:
    checked: set[str] = {*ONE_LINE, "mistyped_key", "wrong_type", "full_error",
                         "plus_algo_key", "plus_top_key", "plus_env_key", "garnet_key_on_taxi",
                         "schema_name"}
    assert checked == set(CASES)


# ----------------------------------------------------------------------------------------
# checked before spending: --cfg job, and every job of a sweep before the first one starts
# ----------------------------------------------------------------------------------------

CHECKS: dict[str, list[str]] = {
    "cfg_job_bad": ["algo=rpg", "R=1.5", "--cfg", "job"],
    "cfg_job_good": ["algo=rpg", "R=0.2", "--cfg", "job"],
    "cfg_all_bad": ["algo=rpg", "--cfg=all", "--resolve", "R=1.5"],
    # job 1 of 2 is invalid: the sweep stops before job 0 trains
    "sweep_bad": ["-m", "algo=rpg", "R=0.1,1.5", "iterations=1", "progress=false"],
    "sweep_bad_last": ["-m", "algo=rpg", "seed=0,1,2,-1", "iterations=1", "progress=false"],
}


@pytest.fixture(scope="module")
def checks(tmp_path_factory: pytest.TempPathFactory
           ) -> dict[str, tuple[Path, subprocess.CompletedProcess[str]]]:
    base = tmp_path_factory.mktemp("cli_checks")
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}

    def run(name: str) -> tuple[Path, subprocess.CompletedProcess[str]]:
        where = base / name
        extra = [f"hydra.sweep.dir={where}"] if "-m" in CHECKS[name] else []
        proc = subprocess.run([sys.executable, str(REPO / "train.py"), *CHECKS[name], *extra],
                              cwd=base, env=env, capture_output=True, text=True, timeout=300,
                              check=False)
        return where, proc

    with ThreadPoolExecutor(max_workers=len(CHECKS)) as pool:
        return dict(zip(CHECKS, pool.map(run, CHECKS), strict=True))


RUN_LINE = "error: invalid config: R=1.5; allowed: a number in [0, 1)"


@pytest.mark.parametrize("name", ["cfg_job_bad", "cfg_all_bad"])
def test_cfg_job_validates_as_a_run_does(checks: dict[str, Any], cli: CliRuns,
                                         name: str) -> None:
    _, proc = checks[name]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == RUN_LINE == cli["out_of_range"][1].stderr.strip()
    assert proc.stdout == ""


def test_cfg_job_of_a_valid_command_prints_the_config(checks: dict[str, Any]) -> None:
    _, proc = checks["cfg_job_good"]
    assert proc.returncode == 0, proc.stderr
    assert yaml.safe_load(proc.stdout)["R"] == 0.2


@pytest.mark.parametrize(("name", "job", "line"), [
    ("sweep_bad", "in job 1 of the sweep's 0-1, before any job started: algo=rpg R=1.5",
     RUN_LINE),
    ("sweep_bad_last", "in job 3 of the sweep's 0-3, before any job started: algo=rpg seed=-1",
     "error: invalid config: seed=-1; allowed: an integer in [0, 2**32)"),
])
def test_a_sweep_checks_every_job_before_the_first_starts(checks: dict[str, Any], name: str,
                                                          job: str, line: str) -> None:
    sweep, proc = checks[name]
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line) and job in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not sweep.exists() or not list(sweep.rglob("summary.json"))
    assert not sweep.exists(), list(sweep.rglob("*"))


# ----------------------------------------------------------------------------------------
# resume= of a run whose config.yaml is damaged
# ----------------------------------------------------------------------------------------

DAMAGED_CONFIGS = {"not_yaml": (b"algo: [unclosed\n  : : bad\n", "is not valid YAML (ParserError"),
                   "binary": (b"\x00\xff\xfe garbage", "is not valid YAML (UnicodeDecodeError"),
                   "a_list": (b"- a\n- b\n", "is not a run's config"),
                   "empty": (b"", "env is missing")}


@pytest.mark.parametrize("kind", sorted(DAMAGED_CONFIGS))
def test_a_damaged_saved_config_is_a_one_line_resume_error(tmp_path: Path, kind: str) -> None:
    """What ``python train.py resume=<dir>`` prints (the CLI case below: the first)."""
    content, piece = DAMAGED_CONFIGS[kind]
    (tmp_path / "config.yaml").write_bytes(content)
    with pytest.raises(ConfigError) as info:
        load_run_config(tmp_path)
    message = str(info.value)
    assert message.startswith(f"invalid config: resume={str(tmp_path)!r}; allowed: a run "
                              "directory whose config.yaml fits the config schemas ("), message
    assert piece in message and "\n" not in message, message


def test_the_cli_refuses_to_resume_a_run_whose_config_is_not_yaml(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_bytes(DAMAGED_CONFIGS["not_yaml"][0])
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    proc = subprocess.run([sys.executable, str(REPO / "train.py"), f"resume={run}"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                          check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"error: invalid config: resume={str(run)!r}; allowed: "), lines
    assert f"{run / 'config.yaml'} is not valid YAML (ParserError" in lines[0], lines
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml"]  # nothing written
