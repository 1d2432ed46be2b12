"""The batched simulator's samples against the model (chi-square, fixed seeds)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch
from torch.overrides import TorchFunctionMode

from robust_ac import TabularMDP
from robust_ac.envs import BatchedSimulator, garnet, make_tabular

Chi2 = Callable[..., tuple[float, float]]


def _outcome_probs(mdp: TabularMDP) -> np.ndarray:
    """(n * A, n + 1): next-state distribution per row ``s * A + a``, terminal as cell n."""
    P = mdp.P.numpy()
    out = np.concatenate([P, (1.0 - P.sum(-1, keepdims=True)).clip(0)], -1)
    return out.reshape(-1, P.shape[0] + 1)


def _all_pairs(mdp: TabularMDP, copies: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Every ``(s, a)`` pair repeated ``copies`` times."""
    rows = torch.arange(mdp.n_states * mdp.n_actions).repeat(copies)
    return rows // mdp.n_actions, rows % mdp.n_actions


def _tally(mdp: TabularMDP, states: torch.Tensor, actions: torch.Tensor, nxt: torch.Tensor,
           terminated: torch.Tensor) -> np.ndarray:
    n, A = mdp.n_states, mdp.n_actions
    outcome = torch.where(terminated, n, nxt)
    flat = (states * A + actions) * (n + 1) + outcome
    return torch.bincount(flat, minlength=n * A * (n + 1)).reshape(n * A, n + 1).numpy()


def _sim(mdp: TabularMDP, seed: int = 0) -> BatchedSimulator:
    return BatchedSimulator(mdp, torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("terminate", [False, True])
def test_next_state_frequencies_match_P(make_mdp: Callable[..., TabularMDP], chi2: Chi2,
                                        terminate: bool) -> None:
    mdp = make_mdp(n=6, A=3, terminate=terminate, seed=1)
    sim = _sim(mdp)
    states, actions = _all_pairs(mdp, 3000)
    nxt, rewards, terminated, *_ = sim.step(states, actions)
    assert nxt.shape == rewards.shape == terminated.shape == states.shape
    counts = _tally(mdp, states, actions, nxt, terminated)
    probs = _outcome_probs(mdp)
    stat, crit = chi2(counts, probs)
    assert stat <= crit, (stat, crit)
    # the test has power: the same counts reject a slightly wrong kernel
    wrong = probs.copy()
    wrong[:, [0, 1]] = 0.9 * probs[:, [0, 1]] + 0.1 * probs[:, [1, 0]]
    assert chi2(counts, wrong)[0] > chi2(counts, wrong)[1]
    np.testing.assert_array_equal(rewards.numpy(), mdp.r[states, actions].numpy())
    assert bool(terminated.any()) == terminate
    # a terminated copy auto-resets to s0 ~ rho
    if terminate:
        restarts = np.bincount(nxt[terminated].numpy(), minlength=6)
        stat, crit = chi2(restarts, mdp.rho.numpy())
        assert stat <= crit


@pytest.mark.parametrize("name", ["sparse_garnet", "taxi", "frozenlake"])
def test_sparse_models(name: str, chi2: Chi2) -> None:
    mdp = {"sparse_garnet": lambda: garnet(20, 4, branching=3, seed=2),
           "taxi": lambda: make_tabular("taxi"),
           "frozenlake": lambda: make_tabular("frozenlake")}[name]()
    sim = _sim(mdp, 1)
    copies = 50 if name == "taxi" else 1000
    states, actions = _all_pairs(mdp, copies)
    nxt, _, terminated, *_ = sim.step(states, actions)
    counts = _tally(mdp, states, actions, nxt, terminated)
    stat, crit = chi2(counts, _outcome_probs(mdp))
    assert stat <= crit
    if name == "taxi":  # deterministic: every copy takes the one outcome
        np.testing.assert_array_equal(counts, copies * _outcome_probs(mdp))


def test_reset_and_sample_states(make_mdp: Callable[..., TabularMDP], chi2: Chi2) -> None:
    mdp = make_mdp(n=7, A=2, seed=3)
    sim = _sim(mdp, 2)
    s0 = sim.reset(50_000)
    stat, crit = chi2(np.bincount(s0.numpy(), minlength=7), mdp.rho.numpy())
    assert stat <= crit
    weights = torch.tensor([0.0, 3.0, 1.0, 0.0, 2.0, 0.0, 4.0], dtype=torch.float64)  # unnormalised
    draws = sim.sample_states(weights, 50_000)
    stat, crit = chi2(np.bincount(draws.numpy(), minlength=7), weights.numpy() / 10)
    assert stat <= crit  # (and no zero-weight state was drawn)


def test_seeded_generator_is_reproducible(make_mdp: Callable[..., TabularMDP]) -> None:
    mdp = make_mdp(n=5, A=2, terminate=True, seed=4)
    states, actions = _all_pairs(mdp, 100)
    a = _sim(mdp, 7).step(states, actions)
    b = _sim(mdp, 7).step(states, actions)
    c = _sim(mdp, 8).step(states, actions)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not torch.equal(a[0], c[0])


@pytest.mark.parametrize("p", [0.0, 0.3, 1.0])
def test_rarl_adversary_jumps_with_the_right_frequency(make_mdp: Callable[..., TabularMDP],
                                                       chi2: Chi2, p: float) -> None:
    mdp = make_mdp(n=5, A=2, terminate=True, seed=5)
    sim = _sim(mdp, 3)
    states, actions = _all_pairs(mdp, 4000)
    target = 2
    adversary = torch.full_like(states, target)
    nxt, _, terminated, *_ = sim.step(states, actions, adversary_states=adversary, adversary_prob=p)
    counts = _tally(mdp, states, actions, nxt, terminated)
    expected = (1 - p) * _outcome_probs(mdp)
    expected[:, target] += p
    stat, crit = chi2(counts, expected)
    assert stat <= crit, (stat, crit)
    if p == 1.0:
        assert (nxt == target).all() and not terminated.any()


class _CountOps(TorchFunctionMode):
    """Counts every torch function / tensor method called inside the mode."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def __torch_function__(self, func: Any, types: Any, args: Any = (),
                           kwargs: Any = None) -> Any:
        self.calls += 1
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("terminate", [False, True])
def test_step_has_no_python_loop_over_copies(make_mdp: Callable[..., TabularMDP],
                                             terminate: bool) -> None:
    """The number of torch calls in one step does not grow with the batch size."""
    mdp = make_mdp(n=6, A=3, terminate=terminate, seed=6)
    counts = []
    for B in (64, 65_536):
        sim = _sim(mdp, 4)
        states = sim.reset(B)
        actions = torch.randint(3, (B,), generator=torch.Generator().manual_seed(0))
        adversary = sim.reset(B)
        with _CountOps() as mode:
            _, _, terminated, *_ = sim.step(states, actions, adversary, 0.1)
        assert bool(terminated.any()) == terminate
        counts.append(mode.calls)
    assert counts[0] == counts[1] and 5 < counts[0] < 60, counts
