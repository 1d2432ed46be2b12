"""Custom tabular models: ``env=npz env.path=<file>`` and ``env=gym env.name=module:EnvId``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from robust_ac.build import build, validate
from robust_ac.config import ConfigError
from robust_ac.envs import garnet, load_npz
from robust_ac.mdp import TabularMDP
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

ROOT = Path(__file__).resolve().parents[1]
TINY = "tests.tiny_toy_text:TinyToyText-v0"


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _save(path: Path, **arrays: object) -> Path:
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


def _model(terminal_prob: float = 0.3) -> TabularMDP:
    return garnet(7, 3, reward="random", seed=5, gamma=0.8, terminal_prob=terminal_prob)


def _equal(a: TabularMDP, b: TabularMDP) -> bool:
    return all(torch.equal(getattr(a, k), getattr(b, k)) for k in ("P", "r", "rho")) and \
        a.gamma == b.gamma


# ------------------------------------------------------------------------------ the format
def test_round_trip_of_to_numpy(tmp_path: Path) -> None:
    mdp = _model()
    path = _save(tmp_path / "m.npz", **mdp.to_numpy())
    assert _equal(load_npz(path), mdp)
    assert load_npz(path, gamma=0.5).gamma == 0.5  # the run's discount wins
    assert mdp.can_terminate and load_npz(path).can_terminate


def test_a_runs_model_trains_again_to_the_same_result(tmp_path: Path) -> None:
    common = ("algo=rpg", "iterations=15", "log_every=5", "progress=false", "R=0.2")
    first = train(compose_cfg(*common, "env=garnet", "env.reward=random", "env.n_states=8",
                              "env.terminal_prob=0.25", "gamma=0.85"), tmp_path / "a")
    again = train(compose_cfg(*common, "env=npz", f"env.path={tmp_path / 'a' / 'mdp.npz'}"),
                  tmp_path / "b")
    for key in ("worst_case_J", "nominal_J", "J_star", "relative_gap"):
        assert again[key] == first[key], key
    assert np.array_equal(np.load(tmp_path / "a" / "policy.npy"),
                          np.load(tmp_path / "b" / "policy.npy"))


def test_the_files_gamma_is_the_default_discount(tmp_path: Path) -> None:
    mdp = _model()
    with_gamma = _save(tmp_path / "g.npz", **mdp.to_numpy())
    arrays = {k: v for k, v in mdp.to_numpy().items() if k != "gamma"}
    without = _save(tmp_path / "nog.npz", **arrays)
    assert compose_cfg("env=npz", f"env.path={with_gamma}").gamma == 0.8
    assert compose_cfg("env=npz", f"env.path={without}").gamma == 0.9
    cfg = validate(compose_cfg("algo=rpg", "env=npz", f"env.path={with_gamma}", "gamma=0.6"))
    assert cfg.gamma == 0.6 and build(cfg).mdp.gamma == 0.6  # the command line wins
    assert build(validate(compose_cfg("algo=rpg", "env=npz",
                                      f"env.path={with_gamma}"))).mdp.gamma == 0.8


def _arrays() -> dict[str, np.ndarray]:
    return _model().to_numpy()


def _with(**changes: object) -> dict[str, object]:
    arrays: dict[str, object] = dict(_arrays())
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    return arrays


def _p_above_one() -> np.ndarray:
    P = _arrays()["P"].copy()
    P[2, 1, 0] += 1e-6 + (1.0 - P[2, 1].sum())
    return P


def _p_negative() -> np.ndarray:
    P = _arrays()["P"].copy()
    P[1, 0, 3] = -0.01
    return P


BAD = {
    "missing P": (_with(P=None), "no array P"),
    "missing rho": (_with(rho=None), "no array rho"),
    "P 2-d": (_with(P=np.ones((7, 7)) / 7), "P has shape (7, 7)"),
    "P not square": (_with(P=np.ones((7, 3, 6)) / 6), "not (n, A, n)"),
    "r shape": (_with(r=np.zeros((7, 2))), "r has shape (7, 2)"),
    "rho shape": (_with(rho=np.ones(6) / 6), "rho has shape (6,)"),
    "row above 1": (_with(P=_p_above_one()), "row P[2, 1] sums to"),
    "negative P": (_with(P=_p_negative()), "P[1, 0, 3] = -0.01 is negative"),
    "negative rho": (_with(rho=np.array([1.5, -0.5, 0, 0, 0, 0, 0])), "rho is not a distribution"),
    "rho sum": (_with(rho=np.ones(7)), "rho is not a distribution"),
    "gamma range": (_with(gamma=np.array(1.0)), "gamma"),
    "gamma shape": (_with(gamma=np.array([0.9, 0.8])), "gamma"),
    "text P": (_with(P=np.array(["a", "b"])), "P has dtype"),
    "nan r": (_with(r=np.full((7, 3), np.nan)), "r has non-finite entries"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_are_one_line_config_errors(tmp_path: Path, case: str) -> None:
    arrays, match = BAD[case]
    path = _save(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ConfigError) as info:
        load_npz(path)
    message = str(info.value)
    assert message.startswith(f"invalid config: env.path='{path}' (") and match in message, \
        message
    assert "allowed:" in message and "\n" not in message


@pytest.mark.parametrize("kind", ["missing", "text", "npy", "directory", "truncated"])
def test_unreadable_files_are_one_line_config_errors(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "m.npz"
    if kind == "text":
        path.write_text("P = [[1]]\n")
    elif kind == "npy":
        path = tmp_path / "m.npy"
        np.save(path, np.ones(3))
    elif kind == "directory":
        path.mkdir()
    elif kind == "truncated":
        _save(path, **_arrays())
        path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ConfigError) as info:
        load_npz(path)
    assert str(info.value).startswith(f"invalid config: env.path='{path}' (")
    assert "\n" not in str(info.value)


def test_train_py_exits_2_with_one_line(tmp_path: Path) -> None:
    bad = _save(tmp_path / "bad.npz", **_with(P=_p_above_one()))
    proc = subprocess.run(
        [sys.executable, "train.py", "algo=rpg", "env=npz", f"env.path={bad}",
         f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: invalid config: env.path='{bad}'")
    assert "sums to" in lines[0]
    assert not (tmp_path / "run").exists()


# -------------------------------------------------------------- gymnasium module:EnvId
def test_a_toy_text_env_from_its_module_trains_through_its_model(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "train.py", "algo=rpg", "env=gym", f"env.name={TINY}", "R=0.1",
         "iterations=30", "progress=false", f"hydra.run.dir={run_dir}"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = np.load(run_dir / "mdp.npz")
    # the model gymnasium's P describes: 3 states, 2 actions, terminating from state 2
    assert data["P"].shape == (3, 2, 3) and data["P"][2, 1].sum() == pytest.approx(0.2)
    assert data["r"][2, 1] == pytest.approx(0.8) and data["r"][0, 1] == pytest.approx(-0.1)
    cfg = validate(compose_cfg("algo=rpg", "env=gym", f"env.name={TINY}"))
    run = build(cfg)
    assert run.mdp is not None and torch.allclose(run.mdp.P, torch.as_tensor(data["P"]))
    assert run.mdp.gamma == 0.99  # env=gym's discount


def test_an_unknown_module_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"env\.name='tests\.no_such_module:Nope-v0'"):
        validate(compose_cfg("algo=rpg", "env=gym", "env.name=tests.no_such_module:Nope-v0"))
