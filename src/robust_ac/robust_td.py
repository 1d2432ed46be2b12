"""Robust TD (paper Alg. 3) and its smoothed tabular form (Alg. 5), batched (docs/method.md §4).

For a fixed policy π, every update draws one nominal transition ``(s, a, r, s', a')`` per
chain and moves the critic by the semi-gradient of the robust TD error

    δ = Q(s,a) - r - γ(1-R) Q(s',a') (1 - terminated) - γR V*,
    V* = smin_σ over states of Σ_a π(a|s) Q(s,a)   (hard min at σ = inf),

``ζ ← ζ - β mean_b δ_b ∇Q(s_b, a_b)`` (the targets carry no gradient). Where the MDP can
terminate, the terminal outcome (value 0) is one of nature's choices in ``V*`` and a
terminal transition bootstraps its nominal part with 0. The ``td_batch`` chains persist
across calls (B parallel copies of the paper's single chain); ``td_batch = 1`` is exactly
the paper's sequential algorithm. With ``explore = ε > 0`` a chain's action is, with
probability ε, a uniform draw instead of π's (the target still bootstraps with
``a' ~ π(.|s')``, so the fixed point is still ``Q^π``; only which pairs are fitted
changes): without it a nearly deterministic π leaves the critic's other actions unfitted,
and the all-actions actor step trusts them (docs/method.md §4).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, critic_table, explore, is_tabular, state_values
from robust_ac.critics import Critic
from robust_ac.envs.protocol import BatchedEnv, Enumerable, Transition
from robust_ac.optim import make_optimizer
from robust_ac.policies import GaussianPolicy
from robust_ac.replay import ReplayBuffer
from robust_ac.uncertainty import RContamination, check_sigma, soft_min
from robust_ac.worst_states import WorstStateMemory

WORST_OVER = ("all", "batch", "memory")
WORST_CANDIDATES = 64  # memory mode: each update's V* is over W's 64 lowest at the last refresh


class RobustTD:
    """Batched (smoothed) robust TD on persistent chains of a ``BatchedEnv``.

    Where ``V*`` is taken (``worst_over``): ``"all"`` every state (a tabular env: exact
    Alg. 3); ``"batch"`` only the states ``s`` and ``s'`` of the current batch (tabular, an
    approximation that over-estimates the worst value); ``"memory"`` the states of a
    ``WorstStateMemory`` (any env; an optimistic adversary, docs/method.md §5): each update takes
    the min over the ``WORST_CANDIDATES`` members lowest at the memory's last refresh (the
    argmin of a critic that moves little within one run), not over all of W. The chains'
    visited states are offered to the memory.

    With ``replay = N > 0`` each update still advances the chains by one transition, stores
    it in a ``ReplayBuffer`` of the last N, and fits a batch drawn uniformly from the
    buffer instead of the current one (``a'`` drawn afresh from π: the fixed point is still
    ``Q^π``, DQN/SAC-style experience replay); ``replay = 0`` is Alg. 3.
    """

    def __init__(self, critic: Critic, env: BatchedEnv, R: float,
                 sigma: float = math.inf, lr: float = 0.05, batch: int = 1,
                 worst_over: str = "all", optimizer: str = "sgd",
                 can_terminate: bool | None = None, restart: float = 0.0,
                 restart_measure: Tensor | None = None,
                 memory: WorstStateMemory | None = None, explore: float = 0.0,
                 replay: int = 0) -> None:
        if worst_over not in WORST_OVER:
            raise ValueError(f"worst_over must be one of {WORST_OVER}, got {worst_over!r}")
        if worst_over in ("all", "batch") and not is_tabular(env):
            raise ValueError(f"worst_over={worst_over!r} needs a tabular env; use 'memory'")
        if worst_over == "memory" and memory is None:
            raise ValueError("worst_over='memory' needs a WorstStateMemory")
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if not 0.0 <= restart <= 1.0:
            raise ValueError(f"restart must lie in [0, 1], got {restart}")
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"explore must lie in [0, 1], got {explore}")
        if replay < 0:
            raise ValueError(f"replay must be >= 0, got {replay}")
        self.explore = float(explore)
        self.replay = ReplayBuffer(replay) if replay > 0 else None
        self.critic, self.env = critic, env
        self.R, self.sigma = RContamination(R).R, check_sigma(sigma)
        self.gamma = env.gamma
        self.worst_over, self.batch = worst_over, int(batch)
        self.memory = memory
        self.can_terminate = env.can_terminate if can_terminate is None else bool(can_terminate)
        self.optimizer = make_optimizer(optimizer, critic.parameters(), lr)
        self.generator = env.generator
        self.restart = float(restart)
        self.restart_measure = restart_measure
        self.states = env.reset(self.batch)  # the chains' current states s_t
        self._return = torch.zeros(self.batch, dtype=torch.float64, device=self.states.device)
        self._length = torch.zeros(self.batch, dtype=torch.long, device=self.states.device)
        if memory is not None:
            memory.add(self.states)

    def _q(self, states: Tensor) -> Tensor:
        return self.critic.q(self.env.observe(states))

    def _q_sa(self, states: Tensor, actions: Tensor) -> Tensor:
        return self.critic.q_sa(self.env.observe(states), actions)

    def v_star(self, policy: Tensor | FrozenPolicy,
                    visited: Tensor | None = None) -> Tensor:
        """``V* = smin_σ(Σ_a π(a|s) Q(s,a))`` over all states, the ``visited`` ones, or W
        (``policy``: a ``FrozenPolicy``, or its table on a tabular env)."""
        if isinstance(policy, Tensor):
            policy = FrozenPolicy(None, self.env, table=policy.detach())
        with torch.no_grad():
            if visited is not None:
                states = torch.unique(visited)
                V = (policy.probs(states) * self._q(states)).sum(-1)
            elif self.worst_over == "memory":
                assert self.memory is not None and policy.policy is not None
                W = self.memory.states
                V = state_values(policy.policy, self.critic, self.env.observe(W),
                                 self.generator)
            else:
                assert policy.table is not None
                V = (policy.table * critic_table(self.critic, self.env)).sum(-1)
            return soft_min(V, self.sigma, self.can_terminate)

    def _table(self) -> Tensor | None:
        """The critic's (n, A) table where V* is over all states, else ``None``."""
        return critic_table(self.critic, self.env) if self.worst_over == "all" else None

    def _v_star_now(self, policy: FrozenPolicy, states: Tensor, next_states: Tensor,
                    pi_worst: Tensor | None, obs_worst: Tensor | None,
                    table: Tensor | None) -> Tensor:
        """``V*`` of the critic for one update (``table``: its ``_table()``)."""
        if table is not None:
            assert policy.table is not None
            V = (policy.table * table).sum(-1)
        elif self.worst_over == "batch":
            return self.v_star(policy, torch.cat([states, next_states]))
        else:
            assert pi_worst is not None and obs_worst is not None
            V = _worst_values(self.critic, pi_worst, obs_worst)
        return soft_min(V, self.sigma, self.can_terminate)

    def _q_boot(self, states: Tensor, actions: Tensor, table: Tensor | None) -> Tensor:
        """``Q(s, a)`` of the critic (``table``: its ``_table()``)."""
        if table is not None:
            return table[states, actions]
        return self._q_sa(states, actions)

    def targets(self, policy: FrozenPolicy, rewards: Tensor, next_states: Tensor,
                next_actions: Tensor, terminated: Tensor, states: Tensor,
                pi_worst: Tensor | None = None, obs_worst: Tensor | None = None) -> Tensor:
        """``r + γ(1-R) Q(s',a') (1-terminated) + γR V*`` (no gradient)."""
        with torch.no_grad():
            table = self._table()
            v_star = self._v_star_now(policy, states, next_states, pi_worst, obs_worst, table)
            q_next = self._q_boot(next_states, next_actions, table)
            q_next = torch.where(terminated, torch.zeros_like(q_next), q_next)
            return rewards + self.gamma * (1.0 - self.R) * q_next + self.gamma * self.R * v_star

    def run(self, policy: Tensor | FrozenPolicy, steps: int) -> dict[str, float]:
        """``steps`` robust TD updates (``T_c`` of Alg. 4) for the fixed ``policy`` (a
        ``FrozenPolicy``, or its (n, A) table on a tabular env).

        Like Alg. 3, each call draws ``a_0 ~ π(.|s_0)`` at the chains' current states. A
        truncated transition (time limit) bootstraps from the state before the reset.
        Returns ``losses/value_loss`` (mean squared TD error over the updates),
        ``transitions`` (simulated transitions) and, where episodes ended, their mean
        undiscounted return and length (``charts/episodic_return``, ``.../episodic_length``;
        episodes cut by a TD restart are not counted).
        """
        if isinstance(policy, Tensor):
            policy = FrozenPolicy(None, self.env, table=policy.detach())
        pi_worst = obs_worst = None
        if self.worst_over == "memory":
            assert self.memory is not None
            candidates = self.memory.lowest(WORST_CANDIDATES)
            pi_worst, obs_worst = _worst_inputs(policy, candidates, self.generator)
        s = self.states
        a = self._behave(policy.sample(s, self.generator))
        total = torch.zeros((), dtype=torch.float64, device=s.device)
        updates = 0
        returns: list[Tensor] = []
        lengths: list[Tensor] = []
        for _ in range(steps):
            # ENV STEP: one nominal transition per chain, a' ~ π(.|s')
            step = self.env.step(s, a)
            s_next = step.next_states
            a_next = policy.sample(s_next, self.generator)
            boot_s, boot_a = s_next, a_next
            if bool(step.truncated.any()):  # bootstrap from the pre-reset successor
                cut = step.truncated
                boot_s = torch.where(_rows(cut, s_next), step.final_states, s_next)
                fresh_a = policy.sample(boot_s, self.generator)
                boot_a = torch.where(_rows(cut, a_next), fresh_a, a_next)
            fit_s, fit_a, fit_r, fit_next, fit_term = (s, a, step.rewards, boot_s,
                                                       step.terminated)
            if self.replay is not None:  # fit a batch of the last N transitions instead
                self.replay.add(s, a, step.rewards, boot_s, step.terminated)
                fit_s, fit_a, fit_r, fit_next, fit_term = self.replay.sample(
                    self.batch, self.generator)
                boot_a = policy.sample(fit_next, self.generator)
            target = self.targets(policy, fit_r, fit_next, boot_a, fit_term, fit_s,
                                  pi_worst, obs_worst)
            # ALGO LOGIC: ζ ← ζ - β mean δ ∇Q(s,a) (semi-gradient)
            delta = self._q_sa(fit_s, fit_a) - target
            self.optimizer.zero_grad(set_to_none=True)
            squared = (delta * delta).mean()
            (0.5 * squared).backward()
            self.optimizer.step()
            total += squared.detach()
            updates += 1
            s, a = self._advance(policy, step, s_next, a_next, returns, lengths)
        self.states = s
        out = {"losses/value_loss": float(total) / max(updates, 1),
               "transitions": float(steps * self.batch)}
        if returns:
            out["charts/episodic_return"] = float(torch.cat(returns).mean())
            out["charts/episodic_length"] = float(torch.cat(lengths).double().mean())
        return out

    def _advance(self, policy: FrozenPolicy, step: Transition, s_next: Tensor, a_next: Tensor,
                 returns: list[Tensor], lengths: list[Tensor]) -> tuple[Tensor, Tensor]:
        """After an update: episode statistics, restarts, the memory; the chains' next
        ``(s, a)``."""
        # EPISODE STATISTICS: undiscounted return and length of the episodes that ended
        self._return += step.rewards
        self._length += 1
        done = step.terminated | step.truncated
        if bool(done.any()):
            returns.append(self._return[done])
            lengths.append(self._length[done])
            self._return = self._return.masked_fill(done, 0.0)
            self._length = self._length.masked_fill(done, 0)
        if self.restart > 0.0:
            s_next, a_next = self._restart(policy, s_next, a_next)
        if self.memory is not None:
            self.memory.add(s_next)
        return s_next, self._behave(a_next)

    def _behave(self, actions: Tensor) -> Tensor:
        """The chains' behaviour: π's actions, each uniform with probability ``explore``."""
        return explore(actions, self.env, self.explore, self.generator)

    def _restart(self, policy: FrozenPolicy, s: Tensor, a: Tensor) -> tuple[Tensor, Tensor]:
        """Move each chain, with probability ``restart``, to a fresh state: ``s ~ μ``
        (``restart_measure``, ρ when ``None``) on a tabular env, a uniform draw from the
        worst-state memory W elsewhere.

        Truncation, not termination: the transition just learned from bootstrapped as
        usual; only the next one starts elsewhere (exploring starts for the critic).
        """
        u = torch.rand(s.shape[0], generator=self.generator, device=s.device,
                       dtype=torch.float64)
        jump = u < self.restart
        if isinstance(self.env, Enumerable):
            measure = self.env.rho if self.restart_measure is None else self.restart_measure
            fresh = self.env.sample_states(measure, s.shape[0])
        else:
            assert self.memory is not None
            W = self.memory.states
            fresh = W[torch.randint(W.shape[0], (s.shape[0],), generator=self.generator,
                                    device=s.device)]
        fresh_a = policy.sample(fresh, self.generator)
        self._return = self._return.masked_fill(jump, 0.0)
        self._length = self._length.masked_fill(jump, 0)
        return torch.where(_rows(jump, s), fresh, s), torch.where(_rows(jump, a), fresh_a, a)

    def state_dict(self) -> dict[str, Any]:
        """The chains' states and the critic optimiser (the critic is saved by its owner)."""
        state = {"states": self.states.clone(), "optimizer": self.optimizer.state_dict(),
                 "episode": (self._return.clone(), self._length.clone())}
        if self.replay is not None:
            state["replay"] = self.replay.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        states = state["states"].to(self.states.device)
        if states.shape != self.states.shape:
            raise ValueError(f"saved TD chains have shape {tuple(states.shape)}, "
                             f"expected {tuple(self.states.shape)}")
        self.states = states
        self.optimizer.load_state_dict(state["optimizer"])
        if "episode" in state:
            self._return, self._length = (t.to(states.device) for t in state["episode"])
        if self.replay is not None and "replay" in state:
            self.replay.load_state_dict(state["replay"])


def _worst_inputs(policy: FrozenPolicy, states: Tensor,
                  generator: torch.Generator, samples: int = 4) -> tuple[Tensor, Tensor]:
    """What ``V`` over W needs during one TD run (π fixed): ``(π(.|s) (|W|, A), obs)`` for
    discrete actions; for continuous ones ``samples`` clipped draws per state and the
    observations repeated to match ((K, |W|, d), (K |W|, ...))."""
    obs = policy.env.observe(states)
    if not policy.continuous:
        return policy.probs(states), obs
    gauss = policy.policy
    assert isinstance(gauss, GaussianPolicy)
    raw = gauss.sample_raw(obs, generator, samples)
    rep = obs.unsqueeze(0).expand(samples, *obs.shape).reshape(-1, *obs.shape[1:])
    return gauss.clip(raw), rep


def _worst_values(critic: Critic, pi_worst: Tensor, obs_worst: Tensor) -> Tensor:
    """``V(s) = E_{a~π} Q(s, a)`` over W from ``_worst_inputs``."""
    if not critic.continuous:
        return (pi_worst * critic.q(obs_worst)).sum(-1)
    k, w = pi_worst.shape[0], pi_worst.shape[1]
    return critic.q_sa(obs_worst, pi_worst.reshape(k * w, -1)).view(k, w).mean(0)


def _rows(mask: Tensor, like: Tensor) -> Tensor:
    """``mask`` (B,) broadcast over the trailing dimensions of a state batch ``like``."""
    return mask.view(-1, *([1] * (like.ndim - 1)))
