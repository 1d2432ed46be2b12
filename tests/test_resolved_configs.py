"""Every run resolves to the values it had before the env files lost their learner keys.

``tests/data/resolved_configs.json`` holds the resolved config of every (env, algo) pair that
validated, and of every experiment, as composed before the learners' values per env family
moved from ``configs/env/*.yaml`` to the algorithm and model files
(``scripts/resolved_configs.py`` wrote it on the unchanged configs). Today's configs must
give each key that still exists the same value, each moved key's new home the old key's
value, and nothing else new but the ``families`` tables.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

from robust_ac.config import MOVED_KEYS

ROOT = Path(__file__).resolve().parents[1]
SNAPSHOT = ROOT / "tests" / "data" / "resolved_configs.json"

# old key -> new key: the learner values that left the env files
MOVED = {
    "env.actor_lr": "algo.actor_lr", "env.critic_lr": "algo.critic_lr",
    "env.pairs": "algo.pairs", "env.critic_steps": "algo.critic_steps",
    "env.td_restart": "algo.td_restart", "env.value_scale": "algo.value_scale",
    "env.lr_schedule": "algo.lr_schedule", "env.critic_lr_schedule": "algo.critic_lr_schedule",
    "env.actor_step": "algo.actor_step", "env.actor_steps": "algo.actor_steps",
    "env.td_explore": "algo.td_explore", "env.td_replay": "algo.td_replay",
    "env.vine_horizon": "algo.vine_horizon", "env.ent_coef": "algo.ent_coef",
    "env.ac_iterations": "algo.iterations",
    "env.policy_hidden": "model.policy_hidden", "env.critic_hidden": "model.critic_hidden",
    "env.policy_head_scale": "model.policy_head_scale", "env.net_dtype": "model.dtype",
}
NEW_TABLES = ("algo.families.", "model.families.")  # the only keys that may be new
# env files added after the snapshot: the box family's values, as env=pendulum gets them
NEW_BOX_ENVS = ("halfcheetah", "hopper", "inverted_pendulum", "walker2d")
NEW_ALGOS = ("robust_sac", "sac")  # algorithms added after the snapshot


def _new(label: str) -> bool:
    algo = label.split()[-1].removeprefix("algo=")
    return _env_of(label) in NEW_BOX_ENVS or algo in NEW_ALGOS


def _env_of(label: str) -> str:
    return label.split()[0].removeprefix("env=")


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("resolved_configs",
                                                  ROOT / "scripts" / "resolved_configs.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def configs() -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """(before, now): the stored configs and today's, of the cases that validate today."""
    before = json.loads(SNAPSHOT.read_text())
    return before, _script().resolved()


def differences(before: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """What differs between one case's old and new resolved config, by the rules above."""
    out = []
    moved_to = {new: old for old, new in MOVED.items() if old in before}
    for key, value in now.items():
        old = key if key in before else moved_to.get(key)
        if old is None:
            if not key.startswith(NEW_TABLES):
                out.append(f"{key} is new")
        elif value != before[old]:
            out.append(f"{key}={value!r}, was {old}={before[old]!r}")
    out += [f"{key} is gone" for key in before if key not in now and key not in MOVED]
    return out


# values changed on purpose since the snapshot, per env: the slow path's own evaluation
# (configs/eval/gym.yaml), a sixteenth of the rollouts and 20 nominal episodes
CHANGED = {env: {"eval.episodes": 20, "eval.rollouts": 4, "eval.starts": 64,
                 "eval.candidates": 64} for env in ("gym", "gym_box")}


@pytest.mark.slow  # composes all 150-odd (env, algo) pairs: 20-30 s
def test_every_key_resolves_to_its_old_value(configs) -> None:
    before, now = configs
    old_cases = sorted(label for label in now if not _new(label))
    assert old_cases == sorted(before), "the cases that validate changed"
    problems = {}
    for label in before:
        changed = CHANGED.get(_env_of(label), {})
        for key, value in changed.items():
            assert now[label][key] == value and before[label][key] != value, (label, key)
        expected = {**before[label], **changed}
        if d := differences(expected, now[label]):
            problems[label] = d
    assert not problems, problems


@pytest.mark.slow  # composes all 150-odd (env, algo) pairs: 20-30 s
def test_the_new_box_envs_get_the_box_familys_values(configs) -> None:
    """Every algo and model key of a MuJoCo case is the one env=pendulum resolves to (the
    seed and the run's own keys aside), and every algorithm that runs on Pendulum runs there."""
    _, now = configs
    for env in NEW_BOX_ENVS:
        cases = {label.replace(f"env={env}", "env=pendulum") for label in now
                 if _env_of(label) == env}
        assert {label for label in now if _env_of(label) == "pendulum"} <= cases, env
        for label in cases & set(now):
            twin, label = now[label], label.replace("env=pendulum", f"env={env}")
            keys = [k for k in twin if k.startswith(("algo.", "model."))]
            assert {k: now[label].get(k) for k in keys} == {k: twin[k] for k in keys}, label


@pytest.mark.slow  # composes all 150-odd (env, algo) pairs: 20-30 s
def test_no_env_file_holds_a_learner_key(configs) -> None:
    _, now = configs
    held = {label: [k for k in cfg if k in MOVED] for label, cfg in now.items()}
    assert not any(held.values()), held


def test_the_refusals_name_the_moved_keys_new_homes() -> None:
    """``env.<moved key>=...`` is refused with the key's new name (``robust_ac.config``
    keeps the same mapping for its message)."""
    assert MOVED_KEYS == MOVED


def test_the_comparison_catches_a_changed_a_new_and_a_lost_value() -> None:
    before = {"env.actor_lr": 0.01, "algo.actor_lr": 0.01, "env.gamma": 0.9, "seed": 0}
    assert not differences(before, {"algo.actor_lr": 0.01, "env.gamma": 0.9, "seed": 0,
                                    "algo.families.tabular.actor_lr": 0.01})
    assert differences(before, {"algo.actor_lr": 0.02, "env.gamma": 0.9, "seed": 0})
    assert differences(before, {"algo.actor_lr": 0.01, "env.gamma": 0.9})
    assert differences(before, {"algo.actor_lr": 0.01, "env.gamma": 0.9, "seed": 0,
                                "algo.new_knob": 1})
    # a moved key's new home compares with the old key where it did not exist before
    assert differences({"env.pairs": 512}, {"algo.pairs": 256})
    assert not differences({"env.pairs": 512}, {"algo.pairs": 512})


def test_a_run_saved_before_the_move_still_loads(tmp_path: Path) -> None:
    """``resume=`` of a run whose ``config.yaml`` still holds the env files' learner keys:
    they are dropped (the resolved algo/model keys hold the same values)."""
    from omegaconf import OmegaConf

    from robust_ac.trainer import load_run_config

    flat = json.loads(SNAPSHOT.read_text())["env=cartpole algo=robust_ac"]
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = nested
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(nested)))
    cfg = load_run_config(tmp_path)
    assert not [k for k in cfg.env if f"env.{k}" in MOVED]
    assert cfg.algo.actor_lr == flat["env.actor_lr"] and cfg.model.dtype == flat["env.net_dtype"]
