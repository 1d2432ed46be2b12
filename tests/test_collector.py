"""The one collection path (``robust_ac.collector``): time limits bootstrap from the final
state, TD chains restart where they are told (the worst-state memory on an env without a
state table), and the geometric-horizon and vine rollouts step through it."""

from __future__ import annotations

import torch
from conftest import random_mdp, random_policy

from robust_ac.actions import FrozenPolicy
from robust_ac.collector import Collector, horizon_rollout
from robust_ac.critics import make_critic
from robust_ac.envs import BatchedSimulator
from robust_ac.envs.classic import BatchedCartPole
from robust_ac.policies import make_policy
from robust_ac.robust_td import RobustTD
from robust_ac.worst_states import WorstStateMemory

torch.set_num_threads(1)

LIMIT = 3  # CartPole's time limit here: every copy is truncated at its third step


def _cartpole(seed: int = 0) -> BatchedCartPole:
    return BatchedCartPole(0.99, torch.Generator().manual_seed(seed), max_episode_steps=LIMIT)


def _push_left(states: torch.Tensor) -> torch.Tensor:
    return torch.zeros(states.shape[0], dtype=torch.long)


def test_chains_bootstrap_a_time_limit_end_from_the_final_state_not_the_reset() -> None:
    """The transition cut by the time limit carries the successor before the reset (clock
    at the limit; the dynamics applied to ``(s, a)``); the chain goes on from ``s0 ~ ρ``."""
    env = _cartpole()
    chains = Collector(env, 16, env.generator)
    steps = list(chains.chains(_push_left, LIMIT))
    last = steps[-1]
    assert not bool(steps[0].terminated.any())
    reference = BatchedCartPole(0.99, torch.Generator().manual_seed(1), max_episode_steps=None)
    expected = reference.step(last.states.clone(), last.actions).next_states  # no time limit
    assert (last.next_states[:, -1] == LIMIT).all()
    assert torch.equal(last.next_states, expected)
    assert (chains.states[:, -1] == 0).all()  # the chains continue from fresh resets
    assert not torch.equal(chains.states[:, :4], last.next_states[:, :4])
    returns, lengths = chains.take_episodes()
    assert returns.tolist() == [float(LIMIT)] * 16 and lengths.tolist() == [LIMIT] * 16


def test_rollout_keeps_the_final_state_of_a_time_limit_end() -> None:
    """``Rollout.final_states`` at a truncation is the pre-reset successor; the next row of
    ``states`` is the reset."""
    env = _cartpole()
    col = Collector(env, 8, env.generator)

    def act(s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        a = _push_left(s)
        return a, a, torch.zeros(s.shape[0], dtype=torch.float64)

    out = col.rollout(act, LIMIT + 1)
    cut = LIMIT - 1
    assert out.ends[cut].all() and not out.terminated[cut].any()
    reference = BatchedCartPole(0.99, torch.Generator(), max_episode_steps=None)
    expected = reference.step(out.states[cut].clone(), out.actions[cut]).next_states
    assert torch.equal(out.final_states[cut], expected)
    assert (out.states[cut + 1][:, -1] == 0).all()
    assert out.episode_returns.tolist() == [float(LIMIT)] * 8


def test_td_restarts_on_an_env_without_a_state_table_draw_from_the_memory() -> None:
    """With ``restart = 1`` every chain jumps after each step: to a member of W (not to ρ)."""
    env = BatchedCartPole(0.99, torch.Generator().manual_seed(0))
    W = torch.zeros(8, 5, dtype=torch.float64)
    W[:, 0] = torch.linspace(1.0, 1.7, 8)  # far from gymnasium's ρ (|x| <= 0.05)
    memory = WorstStateMemory(env, 8, env.generator, initial=W)
    torch.manual_seed(0)
    critic = make_critic("mlp", 4, 2, (8,), index_input=False)
    policy = make_policy("mlp", 4, 2, (8,), index_input=False)
    td = RobustTD(critic, env, 0.1, lr=0.01, batch=32, worst_over="memory", memory=memory,
                  restart=1.0)
    td.run(FrozenPolicy(policy, env), 2)
    member = (td.states[:, None, :] == W[None]).all(-1).any(1)
    assert member.all()


def test_horizon_rollout_stops_each_copy_at_its_horizon_or_termination() -> None:
    """Copy i takes exactly ``min(T_i, time to ⊥)`` steps; the transitions add up."""
    mdp = random_mdp(n=5, A=2, terminate=True, seed=3)
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    frozen = FrozenPolicy(None, env, table=random_policy(5, 2, seed=3))
    starts = env.reset(64)
    horizons = torch.arange(64) % 7
    taken = torch.zeros(64, dtype=torch.long)

    def count(rows: torch.Tensor, step: object) -> None:
        taken[rows] += 1

    end, alive, transitions = horizon_rollout(
        env, lambda t, s, rows: frozen.sample(s, env.generator), starts, horizons, count)
    assert transitions == int(taken.sum())
    assert (taken[alive] == horizons[alive]).all()  # the live ones ran their full horizon
    assert (taken[~alive] <= horizons[~alive]).all() and (taken[~alive] >= 1).all()
    assert torch.equal(end[horizons == 0], starts[horizons == 0])


def test_a_restart_mid_episode_does_not_carry_its_return_into_the_next_episode() -> None:
    """Copies restarted at random mid-episode (``restart_prob``, to ρ) report only episodes
    run from their restart: reward 1 per step and the time limit at ``LIMIT`` steps from a
    reset make every reported return exactly ``LIMIT``. A running return not reset at the
    restart would report the restarted copies' partial returns on top (``> LIMIT``)."""
    env = _cartpole(seed=1)
    col = Collector(env, 32, env.generator)

    def act(s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        a = _push_left(s)
        return a, a, torch.zeros(s.shape[0], dtype=torch.float64)

    out = col.rollout(act, 12, restart_prob=0.4)
    # restarts mid-episode: a new episode after a step that neither the env ended nor the
    # time limit cut (the clock of the pre-reset successor is below the limit)
    mid = out.ends & ~out.terminated & (out.final_states[..., -1] < LIMIT)
    assert int(mid.sum()) > 20
    # some copies finished an episode after having been restarted
    restarted_before = (torch.cumsum(mid.long(), 0) - mid.long()) > 0  # at an earlier step
    natural_ends = out.ends & (out.final_states[..., -1] == LIMIT)
    assert bool((natural_ends & restarted_before).any())
    assert out.episode_returns.numel() > 20
    assert out.episode_returns.tolist() == [float(LIMIT)] * out.episode_returns.numel()
    assert out.episode_lengths.tolist() == [LIMIT] * out.episode_lengths.numel()


def test_a_chain_restart_does_not_carry_its_return_into_the_next_episode() -> None:
    """The same for robust TD's chains (``Collector.chains`` with ``restart``): a chain that
    jumps to a fresh start mid-episode counts its next episode from the jump."""
    env = _cartpole(seed=2)
    chains = Collector(env, 32, env.generator)
    for _ in chains.chains(_push_left, 12, restart=0.4, start=env.reset):
        pass
    returns, lengths = chains.take_episodes()
    assert returns.numel() > 20
    assert returns.tolist() == [float(LIMIT)] * returns.numel()
    assert lengths.tolist() == [LIMIT] * lengths.numel()
