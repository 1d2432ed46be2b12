"""robust_ac.evaluation.perturbed: return and worst-case J over a grid of physical parameters."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch

from robust_ac.actions import FrozenPolicy
from robust_ac.envs.classic import CLASSIC, BatchedCartPole, BatchedPendulum
from robust_ac.envs.protocol import Perturbable
from robust_ac.evaluation.monte_carlo import MonteCarloEvaluator, nominal_returns
from robust_ac.evaluation.perturbed import (
    Grid,
    WorstCaseSettings,
    check_grid,
    evaluate_grid,
    grid_returns,
    linspace,
)
from robust_ac.policies import GaussianPolicy, MLPPolicy

SMALL = WorstCaseSettings(starts=8, rollouts=4, candidates=8, max_steps=60, level=0.9,
                          tail=1e-3)


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _policy(seed: int = 0) -> MLPPolicy:
    torch.manual_seed(seed)
    return MLPPolicy(4, 2, hidden=(8,), index_input=False)


def _balance(states: torch.Tensor) -> torch.Tensor:
    """A CartPole controller: push towards where the pole falls."""
    return (states[:, 2] + 0.5 * states[:, 3] > 0).long()


def test_single_nominal_point_is_the_nominal_evaluator() -> None:
    """One grid point at the env's own value: the worst-case J and its interval are
    ``MonteCarloEvaluator``'s (same seed and settings), the greedy and sampled returns are
    ``nominal_returns`` from a generator with the same seed, episode for episode."""
    env = BatchedCartPole(max_episode_steps=60)
    policy, R, seed = _policy(), 0.1, 5
    res = evaluate_grid(env, policy, Grid.of(length=[0.5]), episodes=12,
                        modes=("greedy", "sampled"), R=R, worst_case=SMALL, seed=seed)
    evaluator = MonteCarloEvaluator(env, R, episodes=12, rollouts=SMALL.rollouts,
                                    starts=SMALL.starts, candidates=SMALL.candidates,
                                    max_steps=SMALL.max_steps, level=SMALL.level, seed=seed,
                                    tail=SMALL.tail)
    logged = evaluator(policy)
    assert res.J[0] == logged["robust/worst_case_J"]
    assert res.J_low[0] == logged["robust/worst_case_J_low"]
    assert res.J_high[0] == logged["robust/worst_case_J_high"]
    assert res.worst_case is not None and evaluator.last is not None
    assert res.worst_case[0].m == evaluator.last.m
    frozen = FrozenPolicy(policy, env)
    greedy = nominal_returns(env, frozen.greedy, 12, 60, torch.Generator().manual_seed(seed))
    assert np.array_equal(res.returns["greedy"][0], greedy.numpy())
    gen = torch.Generator().manual_seed(seed)
    sampled = nominal_returns(env, lambda s: frozen.sample(s, gen), 12, 60, gen)
    assert np.array_equal(res.returns["sampled"][0], sampled.numpy())
    row = res.rows()[0]
    assert row["length"] == 0.5 and row["worst_case_J"] == logged["robust/worst_case_J"]
    assert row["greedy_mean"] == float(greedy.mean())


def test_product_grid_rows_are_each_points_own_env() -> None:
    """A 3 x 2 grid over two parameters in one shrinking batch: each point's returns are
    ``nominal_returns`` on an env built with that point's values (same seed); the batch is
    not the same at every point (the physics matters); the env is left as it was."""
    env = BatchedCartPole(masscart=1.5)  # a run trained away from gymnasium's nominal
    grid = Grid.of(force_mag=[0.5, 2.0, 10.0], length=[0.25, 1.0])
    assert grid.shape == (3, 2) and grid.points[1] == {"force_mag": 0.5, "length": 1.0}
    got = grid_returns(env, _balance, grid.points, 7, 150, torch.Generator().manual_seed(2))
    assert got.shape == (6, 7)
    for row, point in zip(got, grid.points, strict=True):
        alone = BatchedCartPole(masscart=1.5, **point)
        want = nominal_returns(alone, _balance, 7, 150, torch.Generator().manual_seed(2))
        assert torch.equal(row, want), point
    assert len({tuple(r.tolist()) for r in got}) > 1
    assert env.params["masscart"] == 1.5 and env.params["force_mag"] == 10.0


def test_worst_case_per_point_is_the_evaluator_on_that_physics() -> None:
    """Away from the nominal value, the J at a point is the evaluator's on an env built with
    that value; a Gaussian policy (Pendulum) works the same way."""
    env = BatchedPendulum(max_episode_steps=40)
    torch.manual_seed(1)
    policy = GaussianPolicy(3, 1, hidden=(8,), low=[-2.0], high=[2.0])
    res = evaluate_grid(env, policy, Grid.of(g=[5.0, 15.0]), episodes=4, R=0.2,
                        worst_case=SMALL, seed=3)
    for i, g in enumerate([5.0, 15.0]):
        logged = MonteCarloEvaluator(BatchedPendulum(max_episode_steps=40, g=g), 0.2,
                                     episodes=4, rollouts=SMALL.rollouts, starts=SMALL.starts,
                                     candidates=SMALL.candidates, max_steps=SMALL.max_steps,
                                     level=SMALL.level, seed=3, tail=SMALL.tail)(policy)
        assert res.J[i] == logged["robust/worst_case_J"]
    assert res.J[0] != res.J[1]


def test_grids_and_their_checks() -> None:
    values = linspace(0.5, 2.0, 16)
    assert values[0] == 0.5 and values[-1] == 2.0 and len(values) == 16
    with pytest.raises(ValueError, match="num"):
        linspace(0.0, 1.0, 1)
    with pytest.raises(ValueError, match="one or two"):
        Grid.of(length=[1.0], masspole=[1.0], gravity=[1.0])
    env = BatchedCartPole()
    assert all(isinstance(cls(), Perturbable) for cls in CLASSIC.values())
    with pytest.raises(ValueError, match="not a parameter"):
        check_grid(env, Grid.of(mass=[1.0]))
    with pytest.raises(ValueError, match=r"'masspole' = -0\.1"):
        check_grid(env, Grid.of(masspole=[0.1, -0.1]))
    with pytest.raises(ValueError, match="modes"):
        evaluate_grid(env, _policy(), Grid.of(length=[0.5]), modes=("mean",))


def test_the_evaluator_runs_on_rows_that_carry_their_physics() -> None:
    """``MonteCarloEvaluator`` (start states, sampled candidates, rollouts repeated per row,
    copies dropped as they terminate) on an env whose reset rows carry length 0.8 gives the
    numbers of the plain env built with length 0.8, bit for bit."""
    policy = _policy(1)
    kw = {"episodes": 6, "rollouts": 3, "starts": 6, "candidates": 6, "max_steps": 80,
          "level": 0.9, "seed": 4, "tail": 1e-3}
    carrying = BatchedCartPole(max_episode_steps=50, carry_physics=True, length=0.8)
    assert carrying.reset(2).shape == (2, 10)
    plain = BatchedCartPole(max_episode_steps=50, length=0.8)
    got = MonteCarloEvaluator(carrying, 0.1, **kw)(policy)
    want = MonteCarloEvaluator(plain, 0.1, **kw)(policy)
    assert got == want


class _Recorder:
    """A ``Progress`` that keeps what it heard: per stage its total and the units done."""

    def __init__(self) -> None:
        self.stages: list[list] = []

    def start(self, desc: str, total: int, unit: str) -> None:
        self.stages.append([desc, total, unit, 0, False])

    def update(self, n: int = 1, live: int | None = None) -> None:
        self.stages[-1][3] += n

    def finish(self) -> None:
        self.stages[-1][4] = True


def test_progress_hears_every_stage_and_changes_no_number() -> None:
    """The returns are one stage of copy-steps that ends at its total whether the episodes
    end early or run to the limit; the worst-case J one unit per point; the numbers are those
    of a run without progress, bit for bit."""
    env = BatchedCartPole()
    grid = Grid.of(length=[0.25, 1.0], masspole=[0.1, 0.3])
    seen = _Recorder()
    res = evaluate_grid(env, _policy(), grid, episodes=3, max_steps=40, R=0.1,
                        worst_case=SMALL, seed=1, progress=seen)
    plain = evaluate_grid(env, _policy(), grid, episodes=3, max_steps=40, R=0.1,
                          worst_case=SMALL, seed=1)
    assert np.array_equal(res.returns["greedy"], plain.returns["greedy"])
    assert np.array_equal(res.J, plain.J)
    (desc, total, unit, done, closed), (desc_j, points, unit_j, done_j, closed_j) = seen.stages
    assert "4 point(s) x 3 episodes" in desc and unit == "copy-step"
    assert total == done == 4 * 3 * 40 and closed
    assert "R = 0.1" in desc_j and unit_j == "point" and points == done_j == 4 and closed_j
    for steps in (1, 500):  # every copy alive at the limit; every copy ended well before it
        seen = _Recorder()
        grid_returns(env, _balance if steps == 1 else (lambda s: torch.zeros(
            s.shape[0], dtype=torch.long)), grid.points, 2, steps,
            torch.Generator().manual_seed(0), seen)
        assert seen.stages[0][1] == seen.stages[0][3] == 4 * 2 * steps
