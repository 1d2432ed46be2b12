"""Garnet and toy-text models against the real gymnasium envs; the gymnasium adapter."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from robust_ac import RContamination, TabularMDP, robust_value
from robust_ac.envs import garnet, make_tabular

Chi2 = Callable[..., tuple[float, float]]


def _outcome_probs(mdp: TabularMDP) -> np.ndarray:
    """(n, A, n + 1): the next-state distribution with the terminal outcome as cell n."""
    P = mdp.P.numpy()
    return np.concatenate([P, (1.0 - P.sum(-1, keepdims=True)).clip(0)], -1)


def _sample_real_env(env_id: str, rows: list[tuple[int, int]], k: int, seed: int = 0,
                     **kwargs: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step the REAL gymnasium env ``k`` times from each ``(s, a)`` (state set via
    ``unwrapped.s``): outcome counts (rows, n+1), mean and std of the rewards."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    raw = env.unwrapped
    n = int(env.observation_space.n)
    counts = np.zeros((len(rows), n + 1))
    rewards = np.zeros((len(rows), k))
    for i, (s, a) in enumerate(rows):
        for j in range(k):
            raw.s = s
            s_next, reward, terminated, _, _ = raw.step(a)
            counts[i, n if terminated else int(s_next)] += 1
            rewards[i, j] = reward
    env.close()
    return counts, rewards.mean(-1), rewards.std(-1)


def _check_against_real(mdp: TabularMDP, env_id: str, rows: list[tuple[int, int]], k: int,
                        chi2: Chi2, **kwargs: Any) -> None:
    counts, mean_r, std_r = _sample_real_env(env_id, rows, k, **kwargs)
    probs = np.stack([_outcome_probs(mdp)[s, a] for s, a in rows])
    stat, crit = chi2(counts, probs)  # also asserts no zero-probability outcome was seen
    assert stat <= crit, (stat, crit)
    r = np.array([float(mdp.r[s, a]) for s, a in rows])
    assert (np.abs(mean_r - r) <= 6 * std_r / math.sqrt(k) + 1e-12).all()


# ---------------------------------------------------------------- Taxi
def test_taxi_matches_real_env_every_state_and_action(chi2: Chi2) -> None:
    mdp = make_tabular("Taxi-v4")
    assert (mdp.n_states, mdp.n_actions) == (500, 6) and mdp.can_terminate
    P = mdp.P.numpy()
    assert set(np.unique(P)) <= {0.0, 1.0}  # the dry Taxi is deterministic
    rows = [(s, a) for s in range(500) for a in range(6)]
    counts, mean_r, _ = _sample_real_env("Taxi-v4", rows, k=1)
    probs = _outcome_probs(mdp).reshape(-1, 501)
    np.testing.assert_array_equal(counts, probs)  # deterministic: the one outcome, exactly
    np.testing.assert_array_equal(mean_r, mdp.r.numpy().reshape(-1))
    assert int((P.sum(-1) == 0).sum()) > 0  # successful drop-offs terminate


def test_taxi_rho_is_gymnasium_initial_distribution() -> None:
    mdp = make_tabular("taxi")
    env = gym.make("Taxi-v4")
    np.testing.assert_allclose(mdp.rho.numpy(), env.unwrapped.initial_state_distrib,
                               atol=1e-15, rtol=0)
    assert int((mdp.rho > 0).sum()) == 300  # 25 cells x 4 pickup x 3 other destinations


def test_rainy_taxi_matches_real_env(chi2: Chi2) -> None:
    mdp = make_tabular("Taxi-v4", is_rainy=True)
    rng = np.random.default_rng(0)
    rows = [(int(s), int(a)) for s, a in zip(rng.integers(500, size=25),
                                             rng.integers(6, size=25), strict=True)]
    _check_against_real(mdp, "Taxi-v4", rows, 200, chi2, is_rainy=True)
    assert int((mdp.P > 0).sum(-1).max()) > 1


def test_nature_can_move_the_taxi_to_any_of_the_500_states() -> None:
    mdp = make_tabular("taxi", gamma=0.9)
    P = mdp.P.numpy()
    R = 0.2
    unc = RContamination(R)
    never_initial = np.flatnonzero(mdp.rho.numpy() == 0)
    for s_u in [*never_initial[::20], 1, 250, 499]:  # wherever V is lowest, nature goes there
        V = torch.ones(500, dtype=torch.float64)
        V[s_u] = -3.0
        expected = (1 - R) * P @ V.numpy() + R * -3.0
        np.testing.assert_allclose(unc.support(mdp.P, V, can_terminate=True).numpy(), expected,
                                   atol=1e-12, rtol=0)
    # the exact robust value solves the Bellman equation whose min runs over all 500 states
    pi = torch.full((500, 6), 1 / 6, dtype=torch.float64)
    V_pi = robust_value(mdp, pi, R).numpy()
    worst = min(V_pi.min(), 0.0)
    T = (pi.numpy() * (mdp.r.numpy() + mdp.gamma * ((1 - R) * P @ V_pi + R * worst))).sum(-1)
    np.testing.assert_allclose(V_pi, T, atol=1e-9, rtol=0)


# ---------------------------------------------------------------- FrozenLake, CliffWalking
def test_frozenlake_builds_and_matches_real_env(chi2: Chi2) -> None:
    mdp = make_tabular("FrozenLake-v1")
    assert (mdp.n_states, mdp.n_actions) == (16, 4) and mdp.can_terminate
    assert int((mdp.P > 0).sum(-1).max()) == 3  # slippery
    np.testing.assert_array_equal(mdp.rho.numpy(), np.eye(16)[0])
    rows = [(s, a) for s in range(16) for a in range(4)]
    _check_against_real(mdp, "FrozenLake-v1", rows, 200, chi2)
    dry = make_tabular("frozenlake", is_slippery=False)
    assert set(np.unique(dry.P.numpy())) <= {0.0, 1.0}
    _check_against_real(dry, "FrozenLake-v1", rows, 1, chi2, is_slippery=False)


def test_cliffwalking_builds_and_matches_real_env(chi2: Chi2) -> None:
    mdp = make_tabular("CliffWalking-v1", gamma=0.95)
    assert (mdp.n_states, mdp.n_actions) == (48, 4) and mdp.can_terminate
    assert mdp.gamma == 0.95
    np.testing.assert_array_equal(mdp.rho.numpy(), np.eye(48)[36])
    assert float(mdp.r.min()) == -100.0
    rows = [(s, a) for s in range(48) for a in range(4)]
    _check_against_real(mdp, "CliffWalking-v1", rows, 1, chi2)


# ---------------------------------------------------------------- Garnet
def test_garnet_is_seeded() -> None:
    a, b, c = garnet(8, 3, seed=3), garnet(8, 3, seed=3), garnet(8, 3, seed=4)
    assert torch.equal(a.P, b.P) and torch.equal(a.r, b.r)
    assert not torch.equal(a.P, c.P)
    ar, cr = garnet(8, 3, reward="random", seed=3), garnet(8, 3, reward="random", seed=4)
    assert torch.equal(ar.r, garnet(8, 3, reward="random", seed=3).r)
    assert not torch.equal(ar.r, cr.r)


@pytest.mark.parametrize("k", [1, 2, 5, None])
def test_garnet_branching(k: int | None) -> None:
    mdp = garnet(n_states=9, n_actions=4, branching=k, seed=1)
    nnz = (mdp.P > 0).sum(-1)
    assert (nnz == (9 if k is None else k)).all()
    np.testing.assert_allclose(mdp.P.sum(-1).numpy(), 1.0, atol=1e-12, rtol=0)
    assert not mdp.can_terminate
    np.testing.assert_allclose(mdp.rho.numpy(), np.full(9, 1 / 9), atol=1e-15, rtol=0)


def test_garnet_rewards() -> None:
    paper = garnet(5, 3, reward="paper").r.numpy()
    expected = np.zeros((5, 3))
    expected[0, 0] = 1.0
    expected[1:, 1] = 1.0
    np.testing.assert_array_equal(paper, expected)
    rand = garnet(5, 3, reward="random", seed=2).r.numpy()
    assert ((rand >= 0) & (rand < 1)).all() and len(np.unique(rand)) == 15
    via_make = make_tabular("garnet", gamma=0.8, n_states=5, n_actions=3, reward="random",
                            seed=2)
    np.testing.assert_array_equal(via_make.r.numpy(), rand)
    assert via_make.gamma == 0.8


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"n_states": 0}, "n_states"),
    ({"n_actions": 0}, "n_actions"),
    ({"reward": "sparse"}, "reward must be one of"),
    ({"n_actions": 1, "reward": "paper"}, "n_actions >= 2"),
    ({"branching": 0}, "branching"),
    ({"n_states": 4, "branching": 5}, "branching"),
    ({"gamma": 1.0}, "gamma"),
])
def test_garnet_rejects_bad_arguments(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        garnet(**kwargs)


def test_unknown_env_id_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown gymnasium env id"):
        make_tabular("NoSuchEnv-v0")
    with pytest.raises(ValueError, match="tabular model"):
        make_tabular("CartPole-v1")


def test_fickle_taxi_is_rejected_its_model_would_be_wrong() -> None:
    with pytest.raises(ValueError, match="fickle_passenger"):
        make_tabular("Taxi-v4", fickle_passenger=True)
