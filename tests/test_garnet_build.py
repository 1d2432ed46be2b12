"""The Garnet kernel built by blocks is the per-row definition's, bit for bit."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import torch

from robust_ac.envs import garnet

# the module (``robust_ac.envs.garnet`` the attribute is the function)
garnet_module = importlib.import_module("robust_ac.envs.garnet")


def garnet_by_rows(n_states: int, n_actions: int, branching: int | None = None,
                   reward: str = "paper", seed: int = 0,
                   terminal_prob: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference: ``garnet``'s (P, r, rho) as it was written first, one (s, a) row at a
    time."""
    k = n_states if branching is None else branching
    rng = np.random.default_rng(seed)
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            cuts = np.sort(rng.uniform(size=k - 1))
            probs = np.diff(np.concatenate([[0.0], cuts, [1.0]]))
            P[s, a, rng.choice(n_states, size=k, replace=False)] = probs
    if reward == "paper":
        r = np.zeros((n_states, n_actions))
        r[0, 0] = 1.0
        r[1:, 1] = 1.0
    else:
        r = rng.uniform(size=(n_states, n_actions))
    if terminal_prob > 0.0:
        P[rng.uniform(size=(n_states, n_actions)) < terminal_prob] = 0.0
    return P, r, np.full(n_states, 1.0 / n_states)


@pytest.mark.parametrize(("n", "A", "k", "reward", "seed", "terminal_prob"), [
    (1, 1, None, "random", 0, 0.0),  # one state: no cuts, one successor
    (2, 2, 1, "paper", 3, 0.0),  # k = 1: deterministic rows
    (12, 6, None, "paper", 0, 0.0),  # the default Garnet
    (30, 20, None, "random", 5, 0.0),
    (30, 20, 3, "random", 1, 0.3),  # sparse, with terminating pairs
    (200, 4, 7, "paper", 2, 0.1),
    (300, 5, None, "random", 11, 0.05),  # dense rows over several blocks
    (1500, 2, 2, "random", 4, 0.0),
])
@pytest.mark.parametrize("block_draws", [None, 7], ids=["blocks", "small-blocks"])
def test_the_kernel_is_the_per_row_loops(n: int, A: int, k: int | None, reward: str, seed: int,
                                         terminal_prob: float, block_draws: int | None,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    if block_draws is not None:  # many blocks, a last one shorter than the others
        monkeypatch.setattr(garnet_module, "BLOCK_DRAWS", block_draws)
    mdp = garnet(n, A, branching=k, reward=reward, seed=seed, terminal_prob=terminal_prob)
    P, r, rho = garnet_by_rows(n, A, k, reward, seed, terminal_prob)
    assert torch.equal(mdp.P, torch.as_tensor(P))
    assert torch.equal(mdp.r, torch.as_tensor(r))
    assert torch.equal(mdp.rho, torch.as_tensor(rho))


def test_the_comparison_can_fail() -> None:
    """Another seed gives another kernel (the check above is not vacuous)."""
    P, _, _ = garnet_by_rows(12, 6, seed=1)
    assert not torch.equal(garnet(12, 6, seed=0).P, torch.as_tensor(P))


def blocks_by_label_propagation(P: torch.Tensor, max_fraction: float = 0.75) -> torch.Tensor | None:
    """The reference for ``TabularMDP.blocks``: label propagation on every kernel (no test of
    connectedness first)."""
    n = P.shape[0]
    support = (P > 0).any(1).numpy()
    src, dst = np.nonzero(support | support.T)
    labels = np.arange(n)
    while True:
        new = labels.copy()
        np.minimum.at(new, src, labels[dst])
        new = new[new]
        if np.array_equal(new, labels):
            break
        labels = new
    comps = [np.flatnonzero(labels == c) for c in np.unique(labels)]
    L = max(len(c) for c in comps)
    if len(comps) == 1 or L > max_fraction * n:
        return None
    table = np.full((len(comps), L), n)
    for i, c in enumerate(comps):
        table[i, : len(c)] = c
    return torch.as_tensor(table, dtype=torch.long)


@pytest.mark.parametrize(("n", "A", "k", "seed"), [
    (1, 1, None, 0), (12, 6, None, 0), (40, 1, 1, 0), (40, 1, 1, 3), (60, 2, 1, 5),
    (100, 3, 2, 1), (30, 2, 3, 2)])
def test_the_models_structure_is_what_the_full_computation_gives(n: int, A: int, k: int | None,
                                                                 seed: int) -> None:
    """``TabularMDP``'s independent blocks (found after a connectedness test) and sparse
    kernel (listed only after counting the non-zeros) are those of the full computation."""
    mdp = garnet(n, A, branching=k, seed=seed, reward="random")
    expected = blocks_by_label_propagation(mdp.P)
    assert (mdp.blocks is None) == (expected is None)
    if expected is not None:
        assert torch.equal(mdp.blocks, expected)
    flat = mdp.P.reshape(n * A, n)
    nz = flat.nonzero()
    if len(nz) <= 0.1 * n * A * n:
        assert mdp._sparse is not None
        for got, want in zip(mdp._sparse, (nz[:, 0], nz[:, 1], flat[nz[:, 0], nz[:, 1]]),
                             strict=True):
            assert torch.equal(got, want)
    else:
        assert mdp._sparse is None
    if (n, A, k, seed) == (40, 1, 1, 3):  # one successor per state: this one splits in 4
        assert mdp.blocks is not None and mdp.blocks.shape == (4, 29)
