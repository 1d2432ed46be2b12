"""Garnets with terminating pairs (``env.terminal_prob``): a seeded per-pair draw."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from robust_ac.build import build, validate
from robust_ac.config import ConfigError
from robust_ac.envs import garnet
from robust_ac.mdp import TabularMDP
from robust_ac.paths import CONFIG_DIR


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _digest(mdp: TabularMDP) -> str:
    data = mdp.P.numpy().tobytes() + mdp.r.numpy().tobytes() + mdp.rho.numpy().tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


# sha256 of (P, r, rho) from garnet() before terminal_prob existed (commit e4b9170)
BEFORE = {(12, 6, None, "paper", 0): "94ae008271bb72c1",
          (12, 6, None, "random", 3): "50ce892a21d41844",
          (30, 20, 5, "random", 1): "83bdef088603e0ed"}


@pytest.mark.parametrize("key", sorted(BEFORE, key=str))
def test_default_garnets_are_bit_identical_to_before(key: tuple) -> None:
    n, A, k, reward, seed = key
    assert _digest(garnet(n, A, branching=k, reward=reward, seed=seed)) == BEFORE[key]
    assert _digest(garnet(n, A, branching=k, reward=reward, seed=seed,
                          terminal_prob=0.0)) == BEFORE[key]


def test_the_default_config_builds_the_same_garnet() -> None:
    mdp = build(validate(compose_cfg("algo=rpg"))).mdp
    assert mdp is not None and _digest(mdp) == BEFORE[(12, 6, None, "paper", 0)]
    assert not mdp.can_terminate


def test_terminal_pairs_are_a_seeded_per_pair_draw() -> None:
    p, n, A = 0.3, 60, 10
    base = garnet(n, A, reward="random", seed=7)
    mdp = garnet(n, A, reward="random", seed=7, terminal_prob=p)
    sums = mdp.P.sum(-1)
    terminal = sums == 0
    assert torch.equal(mdp.r, base.r)  # the rewards are untouched
    assert torch.equal(mdp.P[~terminal], base.P[~terminal])  # the other rows too
    assert torch.allclose(sums[~terminal], torch.ones((), dtype=sums.dtype), atol=1e-12)
    k, N = int(terminal.sum()), n * A  # Binomial(N, p): within 5 standard deviations
    assert abs(k - p * N) <= 5 * np.sqrt(N * p * (1 - p)), k
    assert mdp.can_terminate
    again = garnet(n, A, reward="random", seed=7, terminal_prob=p)
    other = garnet(n, A, reward="random", seed=8, terminal_prob=p)
    assert torch.equal(again.P, mdp.P)
    assert not torch.equal(other.P.sum(-1) == 0, terminal)


def test_terminal_prob_through_the_config() -> None:
    cfg = validate(compose_cfg("algo=rpg", "env.reward=random", "env.terminal_prob=0.4",
                               "env.seed=2"))
    mdp = build(cfg).mdp
    assert mdp is not None
    expected = garnet(12, 6, reward="random", seed=2, gamma=0.9, terminal_prob=0.4)
    assert torch.equal(mdp.P, expected.P) and mdp.can_terminate


@pytest.mark.parametrize("value", ["1.0", "-0.1", "1.5"])
def test_terminal_prob_out_of_range_is_rejected(value: str) -> None:
    with pytest.raises(ConfigError, match=r"env.terminal_prob=.*allowed: a number in \[0, 1\)"):
        validate(compose_cfg("algo=rpg", f"env.terminal_prob={value}"))
    with pytest.raises(ValueError, match="terminal_prob"):
        garnet(5, 2, terminal_prob=float(value))
