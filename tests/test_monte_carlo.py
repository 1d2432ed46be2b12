"""The Monte-Carlo worst-case J (docs/method.md §5) against the exact closed form of ``mdp.py``.

Tabular envs give the oracle: ``a``, ``b`` of ``V = a + b m`` per state, the robust objective
``J``. Every Monte-Carlo number here is seeded, so each statistical check is a fixed
pass/fail whose threshold a correct estimator misses with probability < 1e-3 or so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import random_mdp, random_policy
from torch import Tensor, nn

from robust_ac.actions import FrozenPolicy
from robust_ac.envs import BatchedSimulator, make_tabular
from robust_ac.envs.protocol import BatchedEnv, Transition
from robust_ac.evaluation.monte_carlo import (
    MCResult,
    MonteCarloEvaluator,
    _visited_states,
    common_worst_case,
    contaminated_value,
    discounted_parts,
    mc_worst_case,
    nominal_returns,
    visited_states,
)
from robust_ac.mdp import (
    TabularMDP,
    _affine_parts,
    contaminated_resolvent,
    evaluate_policy,
    robust_objective,
    visitation,
)
from robust_ac.policies import MLPPolicy, SoftmaxPolicy

Act = Callable[[Tensor], Tensor]


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> Iterator[None]:
    """Small tensors: one torch thread."""
    yield


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def table_act(env: BatchedEnv, pi: Tensor, generator: torch.Generator) -> Act:
    """``a ~ π(.|s)`` from the table ``pi`` (n, A), drawn from ``generator``."""
    frozen = FrozenPolicy(None, env, table=pi)
    return lambda states: frozen.sample(states, generator)


def exact_parts(mdp: TabularMDP, pi: Tensor, R: float) -> tuple[Tensor, Tensor]:
    """``mdp.py``'s ``(a, b)``: ``V = a + b m``."""
    return _affine_parts(mdp, pi, R, contaminated_resolvent(mdp, pi, R))


def binomial_cdf(k: int, n: int, p: float) -> float:
    """``P(X <= k)`` for ``X ~ Binomial(n, p)``."""
    return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k + 1))


R = 0.2
CASES = {  # name -> (MDP, max_steps): γ(1-R) = 0.72, tail 0.72^40 ≈ 2e-6
    "taxi": (lambda: make_tabular("taxi", gamma=0.9), 40),
    "garnet": (lambda: make_tabular("garnet", n_states=20, reward="random", seed=3), 40),
    "terminating": (lambda: random_mdp(terminate=True), 40),
}


# ---------------------------------------------------------------------------- fake envs
class Counter:
    """A ``BatchedEnv`` of float rows ``[position, clock]``: the reward of a step is the
    position, which then grows by 1; terminated when the new position reaches ``end``,
    truncated when the clock reaches ``limit``. Deterministic, so returns are exact."""

    gamma = 0.9
    observation_space = gym.spaces.Box(0.0, np.inf, (1,), np.float64)
    action_space = gym.spaces.Discrete(2)
    device = torch.device("cpu")

    def __init__(self, limit: int | None, end: int | None) -> None:
        self.limit, self.end = limit, end
        self.can_terminate = end is not None
        self.generator = torch.Generator()

    def reset(self, size: int) -> Tensor:
        return torch.zeros(size, 2, dtype=torch.float64)

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        assert actions.shape == states.shape[:1]
        final = states + 1.0
        rewards = states[:, 0].clone()
        terminated = (final[:, 0] >= self.end if self.end is not None
                      else torch.zeros(len(states), dtype=torch.bool))
        truncated = (final[:, 1] >= self.limit if self.limit is not None
                     else torch.zeros_like(terminated)) & ~terminated
        done = terminated | truncated
        nxt = torch.where(done[:, None], self.reset(len(states)), final)
        return Transition(nxt, rewards, terminated, truncated, final)

    def observe(self, states: Tensor) -> Tensor:
        return states[:, :1]


def zeros_act(states: Tensor) -> Tensor:
    return torch.zeros(states.shape[0], dtype=torch.long)


def chain_mdp(gamma: float = 0.9) -> TabularMDP:
    """0 -> 1 -> 2 -> ⊥ deterministically, rewards 1, 2, 3 (one action), start at 0."""
    P = torch.zeros(3, 1, 3, dtype=torch.float64)
    P[0, 0, 1] = P[1, 0, 2] = 1.0
    r = torch.tensor([[1.0], [2.0], [3.0]], dtype=torch.float64)
    return TabularMDP(P, r, gamma, torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64))


# ---------------------------------------------------------------------------- a and b
def test_parts_are_exact_on_a_deterministic_chain() -> None:
    """The convention: the terminating step counts in both parts (``mdp.py``'s a, b)."""
    mdp = chain_mdp()
    env = BatchedSimulator(mdp)
    pi = torch.ones(3, 1, dtype=torch.float64)
    a, b = discounted_parts(env, table_act(env, pi, gen(0)), torch.arange(3), R, 3, 10, gen(0))
    ea, eb = exact_parts(mdp, pi, R)
    c = mdp.gamma * (1 - R)
    assert a[0, 0] == pytest.approx(1 + 2 * c + 3 * c * c, abs=1e-12)
    torch.testing.assert_close(a, ea[:, None].expand(3, 3), rtol=0, atol=1e-12)
    torch.testing.assert_close(b, eb[:, None].expand(3, 3), rtol=0, atol=1e-12)


@pytest.mark.parametrize("end", [None, 5])
def test_truncation_continues_discounted_rollouts_but_ends_episodes(end: int | None) -> None:
    """A time limit of 3: the discounted parts go on from ``final_states`` (rewards 0, 1, 2,
    3, ...; restarting would give 0, 1, 2, 0, ...), the nominal episode stops at 3 steps."""
    env = Counter(limit=3, end=end)
    a, b = discounted_parts(env, zeros_act, env.reset(2), R, 2, 30, gen(0))
    c, gR = env.gamma * (1 - R), env.gamma * R
    steps = 30 if end is None else end  # the step into ``end`` terminates and counts
    assert a.shape == b.shape == (2, 2)
    torch.testing.assert_close(a, torch.full((2, 2), sum(t * c ** t for t in range(steps)),
                                             dtype=torch.float64))
    torch.testing.assert_close(b, torch.full((2, 2), gR * sum(c ** t for t in range(steps)),
                                             dtype=torch.float64))
    ret = nominal_returns(env, zeros_act, 4, 100, gen(0))
    torch.testing.assert_close(ret, torch.full((4,), 0.0 + 1 + 2, dtype=torch.float64))
    # and the contaminated process at R = 0 is the plain discounted return at γ
    mean, se = contaminated_value(env, zeros_act, 0.0, None, 4, 30, gen(0))
    assert se == 0.0
    assert mean == pytest.approx(sum(t * env.gamma ** t for t in range(steps)))


def test_nominal_returns_on_a_geometric_episode() -> None:
    """Reward 1 per step, termination with probability 1/4 each step: E[return] = 4; and
    ``max_steps`` caps the episodes (the terminating copies stop accumulating)."""
    P = torch.tensor([[[0.75]]], dtype=torch.float64)
    mdp = TabularMDP(P, torch.ones(1, 1, dtype=torch.float64), 0.9,
                     torch.ones(1, dtype=torch.float64))
    env = BatchedSimulator(mdp)
    act = table_act(env, torch.ones(1, 1, dtype=torch.float64), gen(1))
    ret = nominal_returns(env, act, 4000, 1000, gen(1))
    assert ret.shape == (4000,)
    assert abs(float(ret.mean()) - 4.0) < 4 * float(ret.std()) / math.sqrt(4000)
    assert float(ret.min()) == 1.0  # the terminating step's reward counts
    capped = nominal_returns(env, act, 4000, 3, gen(1))
    assert set(capped.unique().tolist()) == {1.0, 2.0, 3.0}
    assert float((capped == 3).double().mean()) == pytest.approx(0.75 ** 2, abs=0.03)


@pytest.mark.parametrize("name", list(CASES))
def test_mean_parts_match_the_exact_a_b(name: str) -> None:
    """Per state, the rollout means of ``a`` and ``b`` are ``mdp.py``'s within 5 standard
    errors (over every state of the env)."""
    make, steps = CASES[name]
    mdp = make()
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=1)
    env = BatchedSimulator(mdp)
    a, b = discounted_parts(env, table_act(env, pi, gen(7)), torch.arange(mdp.n_states), R, 48,
                            steps, gen(7))
    ea, eb = exact_parts(mdp, pi, R)
    c = mdp.gamma * (1 - R)
    tail = c ** steps / (1 - c)  # the neglected weight of each part
    n = a.shape[1]
    for est, exact, scale in ((a, ea, float(mdp.r.abs().max())), (b, eb, mdp.gamma * R)):
        # a rare event (a termination) missed by every rollout leaves a zero sample variance:
        # floor the standard error at one event of the whole range among the n rollouts
        se = (est.std(1) / math.sqrt(n)).clamp(min=scale / (1 - c) / n)
        err = (est.mean(1) - exact).abs() - tail * scale
        assert float((err / se).max()) < 5.0, name
    assert float(b.max()) <= mdp.gamma * R / (1 - c) + 1e-12


# ---------------------------------------------------------------------------- coverage
def _coverage(mdp: TabularMDP, candidates: Tensor, seeds: int, steps: int, level: float,
              rollouts: int) -> tuple[int, list[MCResult]]:
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=1)
    J = float(robust_objective(mdp, pi, R))
    env = BatchedSimulator(mdp)
    results = []
    for seed in range(seeds):
        g = gen(100 + seed)
        results.append(mc_worst_case(env, table_act(env, pi, g), R, starts=32,
                                     rollouts=rollouts, candidates=candidates,
                                     sampled_candidates=0, max_steps=steps, level=level,
                                     generator=g, bootstrap=200))
    return sum(r.ci_low <= J <= r.ci_high for r in results), results


@pytest.mark.parametrize(("name", "seeds"), [("taxi", 20), ("garnet", 40), ("terminating", 40)])
def test_interval_covers_the_exact_J_with_all_states(name: str, seeds: int) -> None:
    """C = S: the exact ``robust_objective`` lies in the interval at least at the rate of its
    level (one-sided binomial check: a correct interval fails it with probability < 1e-2)."""
    make, steps = CASES[name]
    mdp = make()
    level = 0.8
    covered, results = _coverage(mdp, torch.arange(mdp.n_states), seeds, steps, level, 16)
    assert binomial_cdf(covered, seeds, level) > 1e-2, (name, covered, seeds)
    assert all(r.n_candidates == mdp.n_states for r in results)
    assert all(r.ci_low <= r.J <= r.ci_high for r in results)


@pytest.mark.parametrize("name", ["garnet", "terminating"])
def test_interval_is_calibrated_with_one_clear_candidate(name: str) -> None:
    """C = {the true worst state} (no near ties): the coverage is close to the level on
    both sides (a conservative interval would fail the upper check)."""
    make, steps = CASES[name]
    mdp = make()
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=1)
    worst = int(evaluate_policy(mdp, pi, R).V.argmin())
    seeds, level = 100, 0.7
    covered, _ = _coverage(mdp, torch.tensor([worst]), seeds, steps, level, 16)
    assert binomial_cdf(covered, seeds, level) > 1e-3, covered
    assert 1 - binomial_cdf(covered - 1, seeds, level) > 1e-3, covered


def test_optimistic_candidates_give_an_upper_bound() -> None:
    """C = the 3 best states (the worst excluded): J is the closed form with the min over C,
    above the exact J by far more than the MC error."""
    mdp, steps = CASES["garnet"][0](), CASES["garnet"][1]
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=1)
    ea, eb = exact_parts(mdp, pi, R)
    ratio = ea / (1 - eb)
    best = ratio.argsort()[-3:]
    J_C = float(mdp.rho @ ea + (mdp.rho @ eb) * ratio[best].min())
    J = float(robust_objective(mdp, pi, R))
    env = BatchedSimulator(mdp)
    g = gen(3)
    res = mc_worst_case(env, table_act(env, pi, g), R, starts=256, rollouts=32,
                        candidates=best, sampled_candidates=0, max_steps=steps, level=0.99,
                        generator=g, bootstrap=200)
    assert res.ci_low <= J_C <= res.ci_high
    assert res.ci_low > J  # optimistic: C misses the worst state
    assert res.worst_state is not None and int(res.worst_state) in best.tolist()


# ---------------------------------------------------------------------------- contaminated
@pytest.mark.parametrize("reward_low", [-1.0, 0.0])
def test_contaminated_process_gives_the_robust_J(reward_low: float) -> None:
    """Simulating the contaminated process (jump to the worst state, or end where ⊥ is the
    worst: rewards >= 0) gives ``robust_objective`` and the Monte-Carlo J."""
    mdp = random_mdp(terminate=True, reward_low=reward_low, seed=2)
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=2)
    J = float(robust_objective(mdp, pi, R))
    env = BatchedSimulator(mdp)
    g = gen(5)
    act = table_act(env, pi, g)
    res = mc_worst_case(env, act, R, starts=512, rollouts=16,
                        candidates=torch.arange(mdp.n_states), sampled_candidates=0,
                        max_steps=60, level=0.95, generator=g, bootstrap=200)
    expected = evaluate_policy(mdp, pi, R)
    if reward_low == 0.0:
        assert float(expected.m) == 0.0 and res.worst_state is None
    else:
        assert res.worst_state is not None
        assert int(res.worst_state) == int(expected.V.argmin())
    mean, se = contaminated_value(env, act, R, res.worst_state, 8000, 100, g)
    assert abs(mean - J) < 4 * se
    mc_se = (res.ci_high - res.ci_low) / (2 * 1.96)
    assert abs(mean - res.J) < 4 * math.hypot(se, mc_se)
    # the negative control: the nominal process (R = 0) is another number
    nominal, se0 = contaminated_value(env, act, 0.0, None, 8000, 100, g)
    assert abs(nominal - J) > 6 * math.hypot(se, se0)


def test_nature_redirects_even_a_terminating_step() -> None:
    """Every nominal step terminates, yet with probability R nature sends the copy to the
    worst state 1 (reward -1): ``J = γR V(1)``, ``V(1) = -1/(1-γR)``, not 0."""
    P = torch.zeros(2, 1, 2, dtype=torch.float64)
    mdp = TabularMDP(P, torch.tensor([[0.0], [-1.0]], dtype=torch.float64), 0.9,
                     torch.tensor([1.0, 0.0], dtype=torch.float64))
    pi = torch.ones(2, 1, dtype=torch.float64)
    J = float(robust_objective(mdp, pi, R))
    assert J == pytest.approx(-0.9 * R / (1 - 0.9 * R))
    env = BatchedSimulator(mdp)
    g = gen(8)
    mean, se = contaminated_value(env, table_act(env, pi, g), R, torch.tensor(1), 4000, 50, g)
    assert abs(mean - J) < 4 * se and se > 0


# ---------------------------------------------------------------------------- candidates
def test_sampled_candidates_follow_the_visitation(chi2: Callable[..., tuple[float, float]]
                                                  ) -> None:
    """The sampled candidates are ``S_T ~ d_ρ`` at the contaminated discount (Alg. 4's law)."""
    mdp = make_tabular("garnet", n_states=8, reward="random", seed=4)
    pi = random_policy(mdp.n_states, mdp.n_actions, seed=4)
    env = BatchedSimulator(mdp)
    g = gen(6)
    env.generator = g
    states, transitions = _visited_states(env, table_act(env, pi, g), 6000,
                                          mdp.gamma * (1 - R), 200, g)
    d = visitation(mdp, pi, R, mdp.rho)
    counts = torch.bincount(states, minlength=mdp.n_states).numpy()
    stat, crit = chi2(counts, d.numpy())
    assert stat < crit
    mean_T = transitions / 6000  # E[T] = c / (1 - c)
    assert mean_T == pytest.approx(0.72 / 0.28, rel=0.1)


def test_sampled_candidates_are_reachable() -> None:
    """States that no rollout from ρ reaches are never candidates."""
    mdp = chain_mdp()
    rho = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    mdp = TabularMDP(mdp.P, mdp.r, mdp.gamma, rho)  # starts at 1: state 0 is unreachable
    env = BatchedSimulator(mdp)
    g = gen(0)
    states, _ = _visited_states(env, table_act(env, torch.ones(3, 1, dtype=torch.float64), g),
                                500, 0.72, 50, g)
    assert set(states.tolist()) == {1, 2}


def two_regions_mdp() -> TabularMDP:
    """From the start 0, action 0 leads to the loop 1 <-> 2 (reward 1), action 1 to 3 and on
    to the trap 4 (reward -1, absorbing; the worst state of every policy)."""
    P = torch.zeros(5, 2, 5, dtype=torch.float64)
    P[0, 0, 1] = P[0, 1, 3] = 1.0
    P[1, :, 2] = P[2, :, 1] = P[3, :, 4] = P[4, :, 4] = 1.0
    r = torch.tensor([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [-1.0, -1.0]],
                     dtype=torch.float64)
    return TabularMDP(P, r, 0.9, torch.tensor([1.0, 0, 0, 0, 0], dtype=torch.float64))


def test_common_candidates_offer_each_policy_the_others_visits() -> None:
    """Policy A never visits the trap, so its own candidates miss nature's best choice and
    its J is far above the exact one; against the pool of both policies' visits, both Js
    are the exact ``robust_objective`` (deterministic here: no Monte-Carlo error)."""
    mdp = two_regions_mdp()
    env = BatchedSimulator(mdp)
    tables = [torch.tensor([[1.0, 0.0]] * 5, dtype=torch.float64),
              torch.tensor([[0.0, 1.0]] * 5, dtype=torch.float64)]
    exact = [float(robust_objective(mdp, pi, R)) for pi in tables]
    kw: dict[str, Any] = {"starts": 4, "rollouts": 2, "max_steps": 80, "level": 0.9,
                          "bootstrap": 50}
    g = gen(0)
    own = mc_worst_case(env, table_act(env, tables[0], g), R, candidates=None,
                        sampled_candidates=64, generator=g, **kw)
    assert own.worst_state is not None and int(own.worst_state) in (0, 1, 2)
    assert own.J > exact[0] + 0.5  # optimistic: the trap is not among A's visits
    makes = [lambda g, pi=pi: table_act(env, pi, g) for pi in tables]
    res = common_worst_case(env, makes, R, sampled_candidates=64, seed=3, **kw)
    for r, J in zip(res, exact, strict=True):
        assert r.n_candidates == 128
        assert r.worst_state is not None and int(r.worst_state) == 4
        assert r.J == pytest.approx(J, abs=1e-6)
    again = common_worst_case(env, makes, R, sampled_candidates=64, seed=3, **kw)
    assert [r.J for r in again] == [r.J for r in res]
    states = visited_states(env, table_act(env, tables[1], g), 200, R, 80, g)
    assert set(states.tolist()) <= {0, 3, 4} and 4 in states.tolist()
    with pytest.raises(ValueError, match="at least one"):
        common_worst_case(env, [], R, sampled_candidates=4, seed=0, **kw)


def test_errors() -> None:
    env = BatchedSimulator(make_tabular("garnet", n_states=5, seed=0))
    act = table_act(env, torch.full((5, 6), 1 / 6, dtype=torch.float64), gen(0))
    kw: dict[str, Any] = {"starts": 4, "rollouts": 2, "candidates": None,
                          "sampled_candidates": 0, "max_steps": 5, "level": 0.9,
                          "generator": gen(0)}
    with pytest.raises(ValueError, match="undefined"):
        mc_worst_case(env, act, R, **kw)
    with pytest.raises(ValueError, match="R must lie"):
        mc_worst_case(env, act, 1.0, **{**kw, "sampled_candidates": 2})
    with pytest.raises(ValueError, match="level"):
        mc_worst_case(env, act, R, **{**kw, "sampled_candidates": 2, "level": 1.0})
    with pytest.raises(ValueError, match="rollouts"):
        discounted_parts(env, act, env.reset(2), R, 0, 5, gen(0))


# ---------------------------------------------------------------------------- evaluator
def _evaluator(env: BatchedEnv, seed: int = 0) -> MonteCarloEvaluator:
    return MonteCarloEvaluator(env, R, episodes=50, rollouts=16, starts=64, candidates=32,
                               max_steps=60, level=0.9, seed=seed)


def test_evaluator_on_taxi_and_determinism() -> None:
    """The metrics, the memory joins C, the same seed gives the same numbers, and the env's
    own generator is left where it was (evaluation never moves training randomness)."""
    mdp = make_tabular("taxi", gamma=0.9)
    env = BatchedSimulator(mdp, generator=gen(11))
    torch.manual_seed(0)
    policy = SoftmaxPolicy(mdp.n_states, mdp.n_actions)
    with torch.no_grad():
        policy.logits.normal_()
    memory = torch.arange(0, 500, 25)
    state = env.generator.get_state()
    out = _evaluator(env)(policy, memory)
    assert torch.equal(env.generator.get_state(), state)
    assert out == _evaluator(env)(policy, memory)
    assert out != _evaluator(env, seed=1)(policy, memory)
    assert out["robust/mc_candidates"] == 20 + 32
    assert out["robust/worst_case_J_low"] <= out["robust/worst_case_J"] \
        <= out["robust/worst_case_J_high"]
    assert out["eval/episodes"] == 50
    assert {"eval/nominal_return_mean", "eval/nominal_return_std", "eval/greedy_return_mean",
            "eval/greedy_return_std", "robust/mc_worst_value"} <= set(out)
    # optimistic: C ⊂ S gives an upper bound of the exact worst case (up to MC error)
    J = float(robust_objective(mdp, policy.matrix().detach(), R))
    assert out["robust/worst_case_J_high"] >= J


def test_evaluator_on_a_feature_env() -> None:
    """An MLP over float observations on an env with a time limit (no enumeration)."""
    env = Counter(limit=7, end=None)
    torch.manual_seed(0)
    policy = MLPPolicy(1, 2, hidden=(8,), index_input=False)
    out = _evaluator(env)(policy)
    assert out["eval/nominal_return_mean"] == out["eval/greedy_return_mean"] == 21.0
    assert out["eval/nominal_return_std"] == 0.0
    c = env.gamma * (1 - R)
    a = sum(t * c ** t for t in range(60))
    b = env.gamma * R * sum(c ** t for t in range(60))
    # every sampled candidate is some position p; the worst is the start (0)
    assert out["robust/worst_case_J"] == pytest.approx(a + b * a / (1 - b))


def test_tail_stops_the_discounted_rollouts_early() -> None:
    """``tail``: the rollouts stop at the first T with ``(γ(1-R))^T <= tail``."""
    env = Counter(limit=None, end=None)
    c = env.gamma * (1 - R)
    T = math.ceil(math.log(1e-3) / math.log(c))
    a, b = discounted_parts(env, zeros_act, env.reset(1), R, 1, 1000, gen(0), tail=1e-3)
    assert float(a) == pytest.approx(sum(t * c ** t for t in range(T)))
    assert float(b) == pytest.approx(env.gamma * R * (1 - c ** T) / (1 - c))
    assert c ** T <= 1e-3 < c ** (T - 1)


def test_evaluator_on_cartpole() -> None:
    """A real classic env with a time limit of 20 and a policy that balances: every nominal
    episode is truncated at 20, nature's worst is ⊥ (rewards > 0), J = Σ_t (γ(1-R))^t."""
    from robust_ac.envs.classic import BatchedCartPole

    class Balance(nn.Module):
        index_input = False

        def probs(self, obs: Tensor) -> Tensor:
            push = torch.sigmoid(50 * (obs[:, 2] + 0.5 * obs[:, 3]))
            return torch.stack([1 - push, push], 1)

    env = BatchedCartPole(gamma=0.99, max_episode_steps=20, generator=gen(0))
    ev = MonteCarloEvaluator(env, R, episodes=20, rollouts=4, starts=16, candidates=8,
                             max_steps=300, level=0.9, seed=0, tail=1e-4)
    out = ev(Balance())
    assert out["eval/nominal_return_mean"] == out["eval/greedy_return_mean"] == 20.0
    c = 0.99 * (1 - R)
    T = math.ceil(math.log(1e-4) / math.log(c))
    assert out["robust/worst_case_J"] == pytest.approx((1 - c ** T) / (1 - c))
    assert out["robust/mc_worst_value"] == 0.0
    assert ev.last is not None and ev.last.worst_state is None
