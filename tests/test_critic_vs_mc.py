"""scripts/critic_vs_mc.py: runs on Pendulum and its Monte-Carlo reference is a return."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import torch

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def test_critic_vs_mc_prints_both_comparisons() -> None:
    proc = subprocess.run([sys.executable, str(SCRIPTS / "critic_vs_mc.py"), "env=pendulum",
                           "algo=ac", "algo.critic_steps=5", "algo.pairs=16", "--rounds", "1",
                           "--states", "8", "--rollouts", "2", "--horizon", "5"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.count("corr") == 4 and "sign agrees" in proc.stdout, proc.stdout


def test_monte_carlo_of_one_step_is_the_reward() -> None:
    sys.path.insert(0, str(SCRIPTS))
    from critic_vs_mc import monte_carlo

    from robust_ac.envs.classic import BatchedPendulum

    env = BatchedPendulum(gamma=0.99, generator=torch.Generator().manual_seed(0))
    states = env.reset(6)
    actions = torch.linspace(-2, 2, 6, dtype=torch.float64).view(-1, 1)

    class Zero:  # a deterministic policy: torque 0
        def sample(self, s: torch.Tensor, g: torch.Generator) -> torch.Tensor:
            return torch.zeros(s.shape[0], 1, dtype=torch.float64)

    one = monte_carlo(env, Zero(), states, actions, 3, 1, env.generator)
    assert torch.allclose(one, env.step(states, actions).rewards)
    two = monte_carlo(env, Zero(), states, actions, 3, 2, env.generator)
    first = env.step(states, actions)
    second = env.step(first.final_states, torch.zeros(6, 1, dtype=torch.float64))
    assert torch.allclose(two, first.rewards + 0.99 * second.rewards)
