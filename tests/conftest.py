"""Shared fixtures: small random MDPs (with or without termination) and random policies."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import torch

from robust_ac import TabularMDP

MDPFactory = Callable[..., TabularMDP]
SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def load_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported as module ``name`` (once; registered in ``sys.modules``,
    which its dataclasses need)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


class RunGroups(Mapping[str, Any]):
    """Named jobs (subprocess runs, mostly) run in groups when first read: reading one job's
    result runs every job of its group at once, in threads (each Python start costs seconds
    on two cores). ``groups`` lists the job names kept apart (e.g. those only ``slow`` tests
    read); the other jobs form one group. ``values`` are plain entries (a base dir)."""

    def __init__(self, jobs: Mapping[str, Callable[[], Any]],
                 groups: Iterable[Iterable[str]] = (), **values: Any) -> None:
        self._jobs = dict(jobs)
        apart = [frozenset(g) & self._jobs.keys() for g in groups]
        rest = frozenset(self._jobs).difference(*apart)
        self._group = {name: group for group in (*apart, rest) for name in group}
        self._done: dict[str, Any] = dict(values)
        self._failed: dict[str, BaseException] = {}

    def __getitem__(self, name: str) -> Any:
        if name not in self._done and name not in self._failed:
            group = self._group[name]  # KeyError: no such job
            todo = [k for k in self._jobs if k in group and k not in self._done]  # in order
            with ThreadPoolExecutor(max_workers=len(todo)) as pool:
                futures = {k: pool.submit(self._jobs[k]) for k in todo}
                for k, f in futures.items():
                    error = f.exception()
                    if error is None:
                        self._done[k] = f.result()
                    else:
                        self._failed[k] = error
        if name in self._failed:
            raise self._failed[name]  # a job that raised fails each test that reads it
        return self._done[name]

    def __iter__(self) -> Iterator[str]:
        return iter({**dict.fromkeys(self._done), **dict.fromkeys(self._jobs)})

    def __len__(self) -> int:
        return len(self._done.keys() | self._jobs.keys())


def random_mdp(n: int = 6, A: int = 3, gamma: float = 0.9, terminate: bool = False,
               seed: int = 0, reward_low: float = -1.0) -> TabularMDP:
    """A dense random MDP; with ``terminate`` about half the rows lose 0-50 % of their mass."""
    rng = np.random.default_rng(seed)
    P = rng.exponential(size=(n, A, n))
    P /= P.sum(-1, keepdims=True)
    if terminate:
        keep = np.where(rng.uniform(size=(n, A, 1)) < 0.5, rng.uniform(0.5, 1.0, (n, A, 1)), 1.0)
        keep[0, 0, 0] = 0.7  # at least one short row
        P *= keep
    r = rng.uniform(reward_low, 1.0, size=(n, A))
    rho = rng.dirichlet(np.ones(n))
    return TabularMDP(P, r, gamma, rho)


def random_policy(n: int, A: int, seed: int = 0) -> torch.Tensor:
    """A strictly positive random stochastic policy (n, A), float64."""
    rng = np.random.default_rng(seed + 10_000)
    return torch.as_tensor(rng.dirichlet(np.ones(A), size=n))


@pytest.fixture
def make_mdp() -> MDPFactory:
    """Factory fixture: ``make_mdp(n=6, A=3, gamma=0.9, terminate=False, seed=0)``."""
    return random_mdp


@pytest.fixture
def make_policy() -> Callable[..., torch.Tensor]:
    """Factory fixture: ``make_policy(n, A, seed=0)``, a strictly positive random policy."""
    return random_policy


def chi_square(counts: np.ndarray, probs: np.ndarray, alpha: float = 1e-3) -> tuple[float, float]:
    """Pearson's statistic of ``counts`` against ``probs`` (same shape; the rows of 2-d input
    are independent multinomials) and its ``1 - alpha`` critical value (Wilson–Hilferty).

    Cells with zero probability must have zero counts (asserted); they carry no dof.
    """
    counts = np.atleast_2d(np.asarray(counts, dtype=float))
    probs = np.atleast_2d(np.asarray(probs, dtype=float))
    assert counts.shape == probs.shape
    assert not counts[probs <= 0].any(), "a zero-probability outcome was sampled"
    sampled = counts.sum(-1) > 0
    counts, probs = counts[sampled], probs[sampled]
    expected = counts.sum(-1, keepdims=True) * probs / probs.sum(-1, keepdims=True)
    live = probs > 0
    stat = float(((counts - expected)[live] ** 2 / expected[live]).sum())
    dof = int(live.sum() - len(counts))
    if dof == 0:
        return stat, 0.0
    z = float(torch.special.ndtri(torch.tensor(1.0 - alpha, dtype=torch.float64)))
    h = 2.0 / (9.0 * dof)
    return stat, dof * (1.0 - h + z * np.sqrt(h)) ** 3


@pytest.fixture
def chi2() -> Callable[..., tuple[float, float]]:
    """The ``chi_square(counts, probs, alpha=1e-3) -> (statistic, critical value)`` helper."""
    return chi_square


@pytest.fixture
def one_thread() -> Iterator[None]:
    """Small tensors: one torch thread is several times faster than the default."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
