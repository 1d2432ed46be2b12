"""Garnet MDPs G(n_states, n_actions) (Archibald et al. 1995; paper §7), optionally with
terminating pairs."""

from __future__ import annotations

import numpy as np
import torch

from robust_ac.mdp import TabularMDP

REWARDS = ("paper", "random")
BLOCK_DRAWS = 1 << 18  # the kernel is finished by blocks of about this many draws (2 MB)


def garnet(n_states: int = 12, n_actions: int = 6, branching: int | None = None,
           reward: str = "paper", seed: int = 0, gamma: float = 0.9,
           terminal_prob: float = 0.0) -> TabularMDP:
    """A random Garnet MDP with a uniform initial distribution.

    Each ``(s, a)`` row moves to ``branching`` distinct next states (all ``n_states`` when
    ``None``, the paper's dense kernels) with probabilities from a uniform random split of
    [0, 1]. ``reward="paper"``: 1 for ``a1`` in ``s1`` or ``a2`` in any other state, else 0
    (paper §7; it needs ``n_actions >= 2``). ``reward="random"``: i.i.d. uniform on [0, 1).

    ``terminal_prob`` makes some pairs terminal, by a per-pair draw: each ``(s, a)``
    independently, with probability ``terminal_prob``, ends the episode after its reward
    (its row of ``P`` is zero; docs/method.md §1: the terminal outcome has value 0). The draw
    comes from the same seeded generator *after* the kernel and the rewards, so the other
    pairs keep the rows of the ``terminal_prob = 0`` Garnet, which is bit-identical to the
    Garnet without the option.
    """
    if n_states < 1 or n_actions < 1:
        raise ValueError(f"n_states and n_actions must be >= 1, got {n_states}, {n_actions}")
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
    if reward == "paper" and n_actions < 2:
        raise ValueError("reward='paper' needs n_actions >= 2 (it rewards a1 in s1, a2 elsewhere)")
    if not 0.0 <= terminal_prob < 1.0:
        raise ValueError(f"terminal_prob must lie in [0, 1), got {terminal_prob}")
    k = n_states if branching is None else int(branching)
    if not 1 <= k <= n_states:
        raise ValueError(f"branching must lie in [1, n_states={n_states}], got {branching}")
    rng = np.random.default_rng(seed)
    P = _kernel(rng, n_states * n_actions, n_states, k).reshape(n_states, n_actions, n_states)
    if reward == "paper":
        r = np.zeros((n_states, n_actions))
        r[0, 0] = 1.0
        r[1:, 1] = 1.0
    else:
        r = rng.uniform(size=(n_states, n_actions))
    if terminal_prob > 0.0:
        P[rng.uniform(size=(n_states, n_actions)) < terminal_prob] = 0.0
    rho = np.full(n_states, 1.0 / n_states)
    return TabularMDP(torch.as_tensor(P), torch.as_tensor(r), gamma, torch.as_tensor(rho))


def _kernel(rng: np.random.Generator, rows: int, n: int, k: int) -> np.ndarray:
    """The (rows, n) kernel, row ``s * n_actions + a`` for ``(s, a)``: ``k`` distinct
    successors with the gaps of ``k - 1`` sorted uniform cuts of [0, 1] as probabilities.

    The draws are the generator's calls of the per-row definition, in its order (for each
    row ``k - 1`` uniforms, then ``rng.choice(n, size=k, replace=False)``; ``choice`` takes
    a varying number of raw draws, so these calls stay a loop; ``rng.random(out=...)`` is
    ``rng.uniform(size=...)`` without the copy: both are the generator's doubles, times 1,
    plus 0); the sorting, the gaps and the scatter into ``P`` run on blocks of rows at once.
    Same seed, same kernel bit for bit (``tests/test_garnet_build.py`` compares it with the
    per-row loop).
    """
    P = np.zeros(rows * n)
    block = max(1, BLOCK_DRAWS // k)  # rows per block
    random, choice = rng.random, rng.choice
    for start in range(0, rows, block):
        m = min(block, rows - start)
        cuts = np.empty((m, k - 1))
        successors = np.empty((m, k), dtype=np.int64)
        for i in range(m):
            random(out=cuts[i])
            successors[i] = choice(n, size=k, replace=False)
        cuts.sort(axis=1)
        gaps = np.empty((m, k))  # np.diff of [0, cuts, 1], written out
        if k == 1:
            gaps[:, 0] = 1.0
        else:
            gaps[:, 0] = cuts[:, 0]
            np.subtract(cuts[:, 1:], cuts[:, :-1], out=gaps[:, 1:-1])
            np.subtract(1.0, cuts[:, -1], out=gaps[:, -1])
        successors += (start + np.arange(m))[:, None] * n  # flat indices into P
        np.put(P, successors, gaps)
    return P.reshape(rows, n)
