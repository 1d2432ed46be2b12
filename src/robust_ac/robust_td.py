"""Robust TD (paper Alg. 3) and its smoothed tabular form (Alg. 5), batched (DESIGN.md §4).

For a fixed policy π, every update draws one nominal transition ``(s, a, r, s', a')`` per
chain and moves the critic by the semi-gradient of the robust TD error

    δ = Q(s,a) - r - γ(1-R) Q(s',a') (1 - terminated) - γR V*,
    V* = smin_σ over states of Σ_a π(a|s) Q(s,a)   (hard min at σ = inf),

``ζ ← ζ - β mean_b δ_b ∇Q(s_b, a_b)`` (the targets carry no gradient). Where the MDP can
terminate, the terminal outcome (value 0) is one of nature's choices in ``V*`` and a
terminal transition bootstraps its nominal part with 0. The ``td_batch`` chains persist
across calls (B parallel copies of the paper's single chain); ``td_batch = 1`` is exactly
the paper's sequential algorithm.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import torch
from torch import Tensor, nn

from robust_ac.critics import Critic
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.sampler import action_table, sample_actions
from robust_ac.uncertainty import RContamination, check_sigma, soft_min

WORST_OVER = ("all", "batch")
OPTIMIZERS = ("sgd", "adam")


def make_optimizer(kind: str, params: Iterable[nn.Parameter], lr: float) -> torch.optim.Optimizer:
    """Plain SGD (the paper's step ``θ ← θ - α g``) or Adam."""
    if kind == "sgd":
        return torch.optim.SGD(params, lr=lr)
    if kind == "adam":
        return torch.optim.Adam(params, lr=lr)
    raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {kind!r}")


class RobustTD:
    """Batched (smoothed) robust TD on persistent chains of a ``BatchedSimulator``.

    ``worst_over="all"`` takes ``V*`` over every state (exact for tabular envs);
    ``"batch"`` only over the states ``s`` and ``s'`` of the current batch, an approximation
    for state spaces too large to enumerate (it over-estimates the worst value).
    """

    def __init__(self, critic: Critic, simulator: BatchedSimulator, R: float,
                 sigma: float = math.inf, lr: float = 0.05, batch: int = 1,
                 worst_over: str = "all", optimizer: str = "sgd",
                 can_terminate: bool | None = None, restart: float = 0.0,
                 restart_measure: Tensor | None = None) -> None:
        if worst_over not in WORST_OVER:
            raise ValueError(f"worst_over must be one of {WORST_OVER}, got {worst_over!r}")
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if not 0.0 <= restart <= 1.0:
            raise ValueError(f"restart must lie in [0, 1], got {restart}")
        self.critic, self.simulator = critic, simulator
        self.R, self.sigma = RContamination(R).R, check_sigma(sigma)
        self.gamma = simulator.mdp.gamma
        self.worst_over, self.batch = worst_over, int(batch)
        self.can_terminate = (simulator.mdp.can_terminate if can_terminate is None
                              else bool(can_terminate))
        self.optimizer = make_optimizer(optimizer, critic.parameters(), lr)
        self.generator = simulator.generator
        self.restart = float(restart)
        self.restart_measure = (simulator.mdp.rho if restart_measure is None
                                else restart_measure)
        self.states = simulator.reset(self.batch)  # the chains' current states s_t

    def worst_value(self, pi: Tensor, visited: Tensor | None = None) -> Tensor:
        """``V* = smin_σ(Σ_a π(a|s) Q(s,a))`` over all states, or over ``visited`` ones."""
        with torch.no_grad():
            if visited is None:
                V = (pi * self.critic.table()).sum(-1)
            else:
                states = torch.unique(visited)
                V = (pi[states] * self.critic.q(states)).sum(-1)
            return soft_min(V, self.sigma, self.can_terminate)

    def targets(self, pi: Tensor, rewards: Tensor, next_states: Tensor, next_actions: Tensor,
                terminated: Tensor, states: Tensor) -> Tensor:
        """``r + γ(1-R) Q(s',a') (1-terminated) + γR V*`` (no gradient)."""
        with torch.no_grad():
            if self.worst_over == "all":
                table = self.critic.table()
                v_star = soft_min((pi * table).sum(-1), self.sigma, self.can_terminate)
                q_next = table[next_states, next_actions]
            else:
                v_star = self.worst_value(pi, torch.cat([states, next_states]))
                q_next = self.critic.q(next_states).gather(1, next_actions[:, None]).squeeze(1)
            q_next = torch.where(terminated, torch.zeros_like(q_next), q_next)
            return rewards + self.gamma * (1.0 - self.R) * q_next + self.gamma * self.R * v_star

    def run(self, policy_table: Tensor, steps: int) -> dict[str, float]:
        """``steps`` robust TD updates (``T_c`` of Alg. 4) for the fixed policy ``policy_table``.

        Like Alg. 3, each call draws ``a_0 ~ π(.|s_0)`` at the chains' current states.
        Returns ``losses/value_loss`` (mean squared TD error over the updates) and
        ``transitions`` (simulated transitions).
        """
        pi = policy_table.detach()
        cum = action_table(pi)
        s = self.states
        a = sample_actions(cum, s, self.generator)
        total = torch.zeros((), dtype=torch.float64, device=s.device)
        for _ in range(steps):
            # ENV STEP: one nominal transition per chain, a' ~ π(.|s')
            s_next, r, terminated = self.simulator.step(s, a)
            a_next = sample_actions(cum, s_next, self.generator)
            target = self.targets(pi, r, s_next, a_next, terminated, s)
            # ALGO LOGIC: ζ ← ζ - β mean δ ∇Q(s,a) (semi-gradient)
            delta = self.critic.q(s).gather(1, a[:, None]).squeeze(1) - target
            self.optimizer.zero_grad(set_to_none=True)
            squared = (delta * delta).mean()
            (0.5 * squared).backward()
            self.optimizer.step()
            total += squared.detach()
            if self.restart > 0.0:
                s_next, a_next = self._restart(cum, s_next, a_next)
            s, a = s_next, a_next
        self.states = s
        return {"losses/value_loss": float(total) / max(steps, 1),
                "transitions": float(steps * self.batch)}

    def _restart(self, cum: Tensor, s: Tensor, a: Tensor) -> tuple[Tensor, Tensor]:
        """Move each chain, with probability ``restart``, to a fresh ``s ~ restart_measure``.

        Truncation, not termination: the transition just learned from bootstrapped as
        usual; only the next one starts elsewhere (exploring starts for the critic).
        """
        u = torch.rand(s.shape[0], generator=self.generator, device=s.device,
                       dtype=torch.float64)
        jump = u < self.restart
        fresh = self.simulator.sample_states(self.restart_measure, s.shape[0])
        fresh_a = sample_actions(cum, fresh, self.generator)
        return torch.where(jump, fresh, s), torch.where(jump, fresh_a, a)

    def state_dict(self) -> dict[str, Any]:
        """The chains' states and the critic optimiser (the critic is saved by its owner)."""
        return {"states": self.states.clone(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        states = state["states"].to(self.states.device)
        if states.shape != (self.batch,):
            raise ValueError(f"saved TD chains have shape {tuple(states.shape)}, "
                             f"expected ({self.batch},)")
        self.states = states
        self.optimizer.load_state_dict(state["optimizer"])
