"""The worst-state memory W (docs/method.md §5): the keeping rule, and W = S is exactly Alg. 3."""

from __future__ import annotations

import torch
from conftest import random_mdp, random_policy

from robust_ac.critics import TabularCritic
from robust_ac.envs import BatchedSimulator
from robust_ac.mdp import robust_q
from robust_ac.robust_td import RobustTD
from robust_ac.worst_states import WorstStateMemory

torch.set_num_threads(1)


def test_refresh_keeps_the_lowest_half_sorted_and_scores_a_bounded_pool() -> None:
    mdp = random_mdp(n=50, A=2, seed=0)
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    memory = WorstStateMemory(env, 8, env.generator, initial=torch.arange(40, 48))
    value = torch.arange(50, dtype=torch.float64).flip(0)  # V(s) = 49 - s: high s is worst
    scored: list[int] = []

    def V(states: torch.Tensor) -> torch.Tensor:
        scored.append(int(states.shape[0]))
        return value[states]

    for _ in range(5):  # 102 visited states, of which 8 are drawn as candidates
        memory.add(torch.randperm(40)[:20])
    memory.add(torch.tensor([49, 48]))
    memory.refresh(V)
    assert scored == [16]  # 8 members + at most capacity (8) candidates
    assert len(memory) == 8
    V_kept = value[memory.states]
    assert torch.equal(V_kept, V_kept.sort().values)  # lowest first
    assert set(memory.lowest(4).tolist()) <= set(range(44, 50))  # the members' worst four, or worse
    assert torch.equal(memory.lowest(3), memory.states[:3])


def test_memory_of_every_state_is_algorithm_3() -> None:
    """worst_over="memory" with W = S (capacity None) gives the same critic as "all"."""
    mdp = random_mdp(n=6, A=3, terminate=True, seed=4)
    pi, R = random_policy(6, 3, seed=4), 0.3
    tables = []
    for mode in ("all", "memory"):
        env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
        memory = WorstStateMemory(env, None, env.generator) if mode == "memory" else None
        critic = TabularCritic(6, 3)
        td = RobustTD(critic, env, R, lr=1.0, batch=256, worst_over=mode, memory=memory)
        for lr, steps in [(5.0, 300), (1.0, 300), (0.2, 300)]:
            for group in td.optimizer.param_groups:
                group["lr"] = lr
            td.run(pi, steps)
        tables.append(critic.table().detach())
    torch.testing.assert_close(tables[0], tables[1], rtol=0, atol=1e-9)
    assert float((tables[1] - robust_q(mdp, pi, R)).abs().max()) < 0.06
