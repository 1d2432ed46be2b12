"""Robust TD (Alg. 3; Alg. 5 its smoothed tabular form) and the critics.

A tabular critic with a fixed policy converges to the exact robust ``Q^π`` (hard and
soft-min, with and without termination); ``td_batch = 1`` is the paper's sequential update
step for step; R = 0 is vanilla TD.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
from conftest import random_mdp, random_policy

from robust_ac.actions import FrozenPolicy, cdf_table, sample_actions
from robust_ac.critics import MLPCritic, TabularCritic, make_critic
from robust_ac.envs import BatchedSimulator, make_tabular
from robust_ac.mdp import TabularMDP, robust_q
from robust_ac.optim import make_optimizer
from robust_ac.replay import ReplayBuffer
from robust_ac.robust_td import RobustTD

torch.set_num_threads(1)


def run_schedule(td: RobustTD, pi: torch.Tensor, schedule: list[tuple[float, int]]) -> None:
    """Robust TD with a piecewise-constant step size (a decreasing schedule)."""
    for lr, steps in schedule:
        for group in td.optimizer.param_groups:
            group["lr"] = lr
        td.run(pi, steps)


def tabular_td(mdp: TabularMDP, R: float, sigma: float, batch: int = 512,
               seed: int = 0) -> tuple[TabularCritic, RobustTD]:
    critic = TabularCritic(mdp.n_states, mdp.n_actions)
    gen = torch.Generator().manual_seed(seed)
    return critic, RobustTD(critic, BatchedSimulator(mdp, gen), R, sigma, lr=1.0, batch=batch)


SCHEDULE = [(5.0, 400), (1.0, 400), (0.2, 400)]


# --------------------------------------------------------------------------- critics


def test_critics_shapes_and_one_hot_equivalence() -> None:
    torch.manual_seed(0)
    states = torch.tensor([0, 3, 3, 6])
    tab = make_critic("tabular", 7, 4)
    assert isinstance(tab, TabularCritic) and tab.q(states).shape == (4, 4)
    assert tab.table().dtype == torch.float64 and float(tab.table().detach().abs().max()) == 0.0
    mlp = make_critic("mlp", 7, 4, hidden=(5, 3), activation="relu")
    assert isinstance(mlp, MLPCritic)
    assert torch.equal(mlp.q(states), mlp.q_one_hot(states))
    assert torch.equal(mlp.table(), mlp.q_one_hot(torch.arange(7)))
    assert mlp.table().dtype == torch.float64
    with pytest.raises(ValueError, match="critic must be one of"):
        make_critic("linear", 7, 4)
    with pytest.raises(ValueError, match="optimizer must be one of"):
        make_optimizer("rmsprop", tab.parameters(), 0.1)


# --------------------------------------------------------------------------- convergence


@pytest.mark.parametrize("sigma", [math.inf, 1.0], ids=["hard", "soft-min"])
def test_tabular_converges_to_robust_q(sigma: float) -> None:
    mdp = make_tabular("garnet", n_states=6, n_actions=3, seed=1, reward="random")
    pi, R = random_policy(6, 3, seed=1), 0.3
    critic, td = tabular_td(mdp, R, sigma)
    run_schedule(td, pi, SCHEDULE)
    exact = robust_q(mdp, pi, R, sigma)
    err = float((critic.table().detach() - exact).abs().max())
    assert err < 0.03
    # the tolerance discriminates: the other min, or the nominal Q, is far away
    other = robust_q(mdp, pi, R, 1.0 if math.isinf(sigma) else math.inf)
    assert float((other - exact).abs().max()) > 10 * err
    assert float((robust_q(mdp, pi, 0.0) - exact).abs().max()) > 10 * err


def test_tabular_converges_with_termination() -> None:
    """Terminal transitions bootstrap the nominal part with 0; V* includes ⊥'s value 0."""
    mdp = random_mdp(n=6, A=3, terminate=True, seed=3)
    pi, R = random_policy(6, 3, seed=1), 0.3
    critic, td = tabular_td(mdp, R, math.inf)
    run_schedule(td, pi, SCHEDULE)
    exact = robust_q(mdp, pi, R)
    err = float((critic.table().detach() - exact).abs().max())
    assert err < 0.06
    # bootstrapping terminal transitions (as if they did not terminate) is detectably wrong
    no_term = TabularMDP(mdp.P / mdp.P.sum(-1, keepdim=True), mdp.r, mdp.gamma, mdp.rho)
    assert float((robust_q(no_term, pi, R) - exact).abs().max()) > 10 * err


def test_mlp_critic_gets_close_on_garnet_12_6() -> None:
    mdp = make_tabular("garnet", n_states=12, n_actions=6, seed=1, reward="random")
    pi, R = random_policy(12, 6, seed=1), 0.2
    torch.manual_seed(0)
    critic = MLPCritic(12, 6, hidden=(20,))
    gen = torch.Generator().manual_seed(0)
    td = RobustTD(critic, BatchedSimulator(mdp, gen), R, lr=0.01, batch=256, optimizer="adam")
    run_schedule(td, pi, [(0.01, 1000), (0.003, 500)])
    exact = robust_q(mdp, pi, R)
    err = (critic.table().detach() - exact).abs()
    assert float(err.max()) < 0.1 * float(exact.abs().max())
    assert float(err.mean()) < 0.1


# --------------------------------------------------------------------------- exactness


def paper_td(mdp: TabularMDP, pi: torch.Tensor, R: float, beta: float, steps: int,
             seed: int, vanilla: bool = False) -> torch.Tensor:
    """Alg. 3 with a Q table, written out one transition at a time (the reference).

    Draws its randomness in the order ``RobustTD`` does: s_0, a_0, then (s', a') per step.
    """
    gen = torch.Generator().manual_seed(seed)
    sim = BatchedSimulator(mdp, gen)
    cum = cdf_table(pi)
    Q = torch.zeros(mdp.n_states, mdp.n_actions, dtype=torch.float64)
    s = sim.reset(1)
    a = sample_actions(cum, s, gen)
    for _ in range(steps):
        s_next, r, term, *_ = sim.step(s, a)
        a_next = sample_actions(cum, s_next, gen)
        i, j, i2, j2 = int(s), int(a), int(s_next), int(a_next)
        q_next = 0.0 if bool(term) else float(Q[i2, j2])
        if vanilla:
            target = float(r) + mdp.gamma * q_next
        else:
            V = (pi * Q).sum(-1)
            v_star = float(V.min())
            if mdp.can_terminate:
                v_star = min(v_star, 0.0)
            target = float(r) + mdp.gamma * (1 - R) * q_next + mdp.gamma * R * v_star
        delta = float(Q[i, j]) - target
        Q[i, j] = Q[i, j] - beta * delta
        s, a = s_next, a_next
    return Q


@pytest.mark.parametrize("terminate", [False, True])
def test_batch_of_one_is_the_papers_sequential_algorithm(terminate: bool) -> None:
    mdp = random_mdp(n=5, A=3, terminate=terminate, seed=2)
    pi, R, beta = random_policy(5, 3, seed=2), 0.25, 0.3
    critic, td = tabular_td(mdp, R, math.inf, batch=1, seed=11)
    for group in td.optimizer.param_groups:
        group["lr"] = beta
    td.run(pi, 500)
    reference = paper_td(mdp, pi, R, beta, 500, seed=11)
    assert torch.allclose(critic.table().detach(), reference, atol=1e-12, rtol=0)
    assert float(reference.abs().max()) > 0.5  # it learned something


def test_zero_radius_is_vanilla_td() -> None:
    """R = 0: the target is r + γ Q(s', a') (0 after termination), as in vanilla TD."""
    mdp = random_mdp(n=5, A=3, terminate=True, seed=4)
    pi, beta = random_policy(5, 3, seed=4), 0.3
    critic, td = tabular_td(mdp, 0.0, math.inf, batch=1, seed=12)
    for group in td.optimizer.param_groups:
        group["lr"] = beta
    td.run(pi, 500)
    reference = paper_td(mdp, pi, 0.0, beta, 500, seed=12, vanilla=True)
    assert torch.allclose(critic.table().detach(), reference, atol=1e-12, rtol=0)
    # ... and the robust reference at R > 0 differs
    assert not torch.allclose(reference, paper_td(mdp, pi, 0.3, beta, 500, seed=12))


def test_worst_over_batch_is_the_min_over_visited_states() -> None:
    mdp = make_tabular("garnet", n_states=6, n_actions=2, seed=0, reward="random")
    pi = random_policy(6, 2, seed=0)
    critic = TabularCritic(6, 2)
    with torch.no_grad():
        critic.values.copy_(torch.arange(12, dtype=torch.float64).reshape(6, 2))
    td = RobustTD(critic, BatchedSimulator(mdp, torch.Generator().manual_seed(0)), 0.2,
                  worst_over="batch")
    V = (pi * critic.values).sum(-1).detach()
    visited = torch.tensor([4, 2, 4, 5])
    assert float(td.v_star(pi, visited)) == float(V[[2, 4, 5]].min())
    assert float(td.v_star(pi)) == float(V.min()) < float(td.v_star(pi, visited))
    # soft-min over the visited states counts each state once
    soft = RobustTD(critic, td.env, 0.2, sigma=2.0, worst_over="batch")
    expected = -torch.logsumexp(-2.0 * V[[2, 4, 5]], 0) / 2.0
    assert torch.allclose(soft.v_star(pi, visited), expected)
    with pytest.raises(ValueError, match="worst_over"):
        RobustTD(critic, td.env, 0.2, worst_over="some")


def test_batch_mode_runs_and_learns() -> None:
    mdp = make_tabular("garnet", n_states=6, n_actions=3, seed=1, reward="random")
    pi, R = random_policy(6, 3, seed=1), 0.3
    critic = TabularCritic(6, 3)
    td = RobustTD(critic, BatchedSimulator(mdp, torch.Generator().manual_seed(0)), R, lr=5.0,
                  batch=512, worst_over="batch")
    run_schedule(td, pi, SCHEDULE)
    # a batch of 512 visits every state: the approximation is exact here
    assert float((critic.table().detach() - robust_q(mdp, pi, R)).abs().max()) < 0.03


@pytest.mark.parametrize("options", [{}, {"replay": 100}], ids=["alg3", "replay"])
def test_state_dict_resumes_bit_for_bit(options: dict[str, float]) -> None:
    """A fresh RobustTD loaded from a state dict continues exactly (chains, optimiser, the
    replay buffer)."""
    mdp = random_mdp(n=6, A=3, terminate=True, seed=5)
    pi = random_policy(6, 3, seed=5)
    torch.manual_seed(0)
    critic = MLPCritic(6, 3, hidden=(8,))
    gen = torch.Generator().manual_seed(3)

    def make() -> RobustTD:
        return RobustTD(critic, BatchedSimulator(mdp, gen), 0.2, lr=0.01, batch=16,
                        optimizer="adam", restart=0.1, **options)  # type: ignore[arg-type]

    td = make()
    td.run(pi, 20)
    saved = (copy.deepcopy(critic.state_dict()), copy.deepcopy(td.state_dict()),
             gen.get_state())
    td.run(pi, 20)
    first = critic.table().detach().clone()
    critic.load_state_dict(saved[0])
    td = make()
    td.load_state_dict(saved[1])
    gen.set_state(saved[2])
    td.run(pi, 20)
    assert torch.equal(critic.table().detach(), first)


def test_restarts_cover_states_rho_never_reaches() -> None:
    """``restart`` moves chains to fresh states from the restart measure (exploring starts)."""
    mdp = make_tabular("garnet", n_states=6, n_actions=2, seed=0, reward="random")
    P = mdp.P.clone()
    P[:, :, 5] = 0.0  # state 5 is never reached ...
    P = P / P.sum(-1, keepdim=True)
    rho = torch.tensor([0.2, 0.2, 0.2, 0.2, 0.2, 0.0], dtype=torch.float64)  # ... nor started in
    mdp = TabularMDP(P, mdp.r, mdp.gamma, rho)
    pi = random_policy(6, 2, seed=0)
    uniform = torch.full((6,), 1 / 6, dtype=torch.float64)
    for restart, visits_5 in [(0.0, False), (0.2, True)]:
        critic = TabularCritic(6, 2)
        td = RobustTD(critic, BatchedSimulator(mdp, torch.Generator().manual_seed(0)), 0.2,
                      lr=1.0, batch=64, restart=restart, restart_measure=uniform)
        td.run(pi, 50)
        assert bool((critic.values[5] != 0).any()) == visits_5


def test_exploring_actions_keep_the_fixed_point_and_fit_actions_pi_never_takes() -> None:
    """``explore``: a chain's action is uniform with probability ε, the target still uses π,
    so TD still converges to the robust ``Q^π``, now also where π(a|s) = 0."""
    mdp = make_tabular("garnet", n_states=6, n_actions=3, seed=1, reward="random")
    pi = random_policy(6, 3, seed=1)
    pi[:, 2] = 0.0  # π never takes action 2
    pi = pi / pi.sum(-1, keepdim=True)
    R = 0.3
    exact = robust_q(mdp, pi, R)
    errors = {}
    for eps in (0.0, 0.3):
        critic = TabularCritic(6, 3)
        td = RobustTD(critic, BatchedSimulator(mdp, torch.Generator().manual_seed(0)), R,
                      lr=1.0, batch=512, explore=eps)
        run_schedule(td, pi, SCHEDULE)
        errors[eps] = (critic.table().detach() - exact).abs()
    assert float(errors[0.3].max()) < 0.05  # every action, action 2 included
    assert float(errors[0.0][:, 2].max()) > 1.0  # on-policy TD never fits action 2
    assert float(errors[0.0][:, :2].max()) < 0.05
    with pytest.raises(ValueError, match="explore must lie in"):
        RobustTD(TabularCritic(6, 3), BatchedSimulator(mdp, torch.Generator()), R, explore=2.0)


def test_value_scale_is_the_identity_until_set_and_then_shift_plus_scale() -> None:
    torch.manual_seed(0)
    critic = MLPCritic(7, 4, hidden=(5,), index_input=True)
    states = torch.arange(7)
    raw = critic.net(states)
    assert torch.equal(critic.q(states), raw)  # 0 + 1 * y, bit for bit
    critic.output.set(-100.0, 50.0)
    assert torch.allclose(critic.q(states), -100.0 + 50.0 * raw)
    assert torch.allclose(critic.table(), critic.q_one_hot(states))
    with pytest.raises(ValueError, match="must be positive"):
        critic.output.set(0.0, 0.0)


# --------------------------------------------------------------------------- replay


def test_replay_buffer_keeps_the_last_n_and_round_trips() -> None:
    buf = ReplayBuffer(5)
    for start in (0, 3, 6):  # 9 transitions into 5 slots: 4..8 remain
        s = torch.arange(start, start + 3)
        buf.add(s, s % 2, s.double(), s + 1, s > 7)
    assert len(buf) == 5
    assert sorted(buf.data["states"].tolist()) == [4, 5, 6, 7, 8]
    states, actions, rewards, nxt, term = buf.sample(200, torch.Generator().manual_seed(0))
    assert set(states.tolist()) == {4, 5, 6, 7, 8}
    assert torch.equal(nxt, states + 1) and torch.equal(rewards, states.double())
    assert torch.equal(actions, states % 2) and torch.equal(term, states > 7)
    copy_ = ReplayBuffer(5)
    copy_.load_state_dict(buf.state_dict())
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert all(torch.equal(a, b) for a, b in zip(buf.sample(7, g1), copy_.sample(7, g2),
                                                 strict=True))
    with pytest.raises(ValueError, match="capacity must be"):
        ReplayBuffer(0)


@pytest.mark.parametrize("terminate", [False, True], ids=["no-termination", "termination"])
def test_replay_converges_to_the_current_policys_robust_q(terminate: bool) -> None:
    """Transitions stored under an older policy π1 still sample the nominal kernel; the
    target draws a' from the current π2, so replayed TD converges to the robust Q^{π2}."""
    mdp = random_mdp(n=6, A=3, terminate=terminate, seed=7)
    pi1, pi2, R = random_policy(6, 3, seed=1), random_policy(6, 3, seed=2), 0.3
    critic = TabularCritic(6, 3)
    td = RobustTD(critic, BatchedSimulator(mdp, torch.Generator().manual_seed(0)), R,
                  lr=1.0, batch=512, replay=10**6)
    td.run(pi1, 400)  # the buffer is mostly π1's transitions from here on
    run_schedule(td, pi2, SCHEDULE)
    table = critic.table().detach()
    err = float((table - robust_q(mdp, pi2, R)).abs().max())
    assert err < 0.06
    assert float((robust_q(mdp, pi1, R) - robust_q(mdp, pi2, R)).abs().max()) > 10 * err
    with pytest.raises(ValueError, match="replay must be"):
        RobustTD(TabularCritic(6, 3), td.env, R, replay=-1)


# ------------------------------------------------------------------ V* over the memory
def test_v_star_over_the_memory_is_the_min_over_its_lowest_candidates_not_the_first() -> None:
    """Memory mode: V* is the min of ``Σ_a π(a|s) Q(s,a)`` over the memory's candidates (up
    to ``WORST_CANDIDATES`` of them), here every member, not over the first alone."""
    from robust_ac.targets import WORST_CANDIDATES
    from robust_ac.worst_states import WorstStateMemory

    mdp = random_mdp(n=6, A=2, seed=0)  # no termination: no ⊥
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    members = torch.tensor([3, 0, 5, 1])
    memory = WorstStateMemory(env, 4, env.generator, initial=members)
    pi = random_policy(6, 2, seed=0)
    critic = TabularCritic(6, 2)
    with torch.no_grad():
        critic.values.copy_(torch.tensor([[2.0, 1.0], [-3.0, -2.0], [0.5, 0.0],
                                          [4.0, 5.0], [9.0, 9.0], [1.0, -1.0]],
                                         dtype=torch.float64))
    td = RobustTD(critic, env, 0.2, worst_over="memory", memory=memory)
    V = (pi * critic.values.detach()).sum(-1)
    assert WORST_CANDIDATES >= len(members)
    assert float(td.v_star(pi)) == float(V[members].min()) == float(V[1])
    assert float(V[1]) < float(V[3])  # the first member is not the worst


def test_v_star_over_the_memory_with_continuous_actions_is_the_mean_over_the_draws() -> None:
    """``V(s) = E_{a~π} Q(s, a)`` over W for a Gaussian policy: the mean of ``Q`` over the
    draws robust TD holds for the run (4 per state, from the training generator), here with
    ``Q(s, a) = -a²``."""
    from robust_ac.critics import ContinuousCritic
    from robust_ac.envs.classic import BatchedPendulum
    from robust_ac.policies import GaussianPolicy
    from robust_ac.targets import TD_VALUE_SAMPLES
    from robust_ac.worst_states import WorstStateMemory

    env = BatchedPendulum(0.99, torch.Generator().manual_seed(0), "cpu", None, {})
    memory = WorstStateMemory(env, 6, env.generator)
    policy = GaussianPolicy(3, 1, hidden=(), low=[-2.0], high=[2.0])
    with torch.no_grad():
        policy.net[0].weight.fill_(0.3)
        policy.log_std.fill_(0.0)
    critic = ContinuousCritic(3, 1, hidden=())
    critic.q_sa = lambda obs, a: -(a ** 2).sum(-1)  # type: ignore[method-assign]
    td = RobustTD(critic, env, 0.1, worst_over="memory", memory=memory)
    state = env.generator.get_state()
    v_star = float(td.v_star(FrozenPolicy(policy, env)))
    replay = torch.Generator().manual_seed(0)
    replay.set_state(state)
    with torch.no_grad():
        obs = env.observe(memory.lowest(64))
        draws = policy.clip(policy.sample_raw(obs, replay, TD_VALUE_SAMPLES))  # (K, |W|, 1)
    q = -(draws ** 2).sum(-1)  # (K, |W|)
    assert abs(v_star - float(q.mean(0).min())) < 1e-12
    assert abs(v_star - float(q.max(0).values.min())) > 1e-3  # the test can fail
