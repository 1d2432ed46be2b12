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

The chains are a ``robust_ac.collector.Collector`` (``Collector.chains``: the env steps, the
bootstrap at time limits, restarts, episode statistics, the worst-state memory fed); this
module is the TD learner on its transitions, with ``V*`` from ``robust_ac.targets``'s
``WorstValue`` and the target from ``targets.td_target``.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, explore, is_tabular
from robust_ac.collector import ChainStep, Collector
from robust_ac.critics import Critic
from robust_ac.envs.protocol import BatchedEnv, Enumerable
from robust_ac.optim import make_optimizer
from robust_ac.replay import ReplayBuffer
from robust_ac.targets import WORST_OVER, WorstValue, td_target
from robust_ac.uncertainty import RContamination, check_sigma
from robust_ac.worst_states import WorstStateMemory


class RobustTD:
    """Batched (smoothed) robust TD on persistent chains of a ``BatchedEnv``.

    Where ``V*`` is taken (``worst_over``, ``targets.WorstValue``): ``"all"`` every state (a
    tabular env: exact Alg. 3); ``"batch"`` only the states ``s`` and ``s'`` of the current
    batch (tabular, an approximation that over-estimates the worst value); ``"memory"`` the
    states of a ``WorstStateMemory`` (any env; an optimistic adversary, docs/method.md §5): each
    update takes the min over the ``targets.WORST_CANDIDATES`` members lowest at the memory's last
    refresh (the argmin of a critic that moves little within one run), not over all of W.
    The chains' visited states are offered to the memory.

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
        self.worst = WorstValue(critic, env, self.sigma, self.can_terminate, worst_over, memory)
        self.optimizer = make_optimizer(optimizer, critic.parameters(), lr)
        self.generator = env.generator
        self.restart = float(restart)
        self.restart_measure = restart_measure
        self.collector = Collector(env, self.batch, self.generator)  # the chains' states s_t
        self._last_batch: Tensor | None = None  # batch mode: the states of the last V*
        if memory is not None:
            memory.add(self.collector.states)

    @property
    def states(self) -> Tensor:
        """The chains' current states."""
        return self.collector.states

    def v_star(self, policy: Tensor | FrozenPolicy,
               visited: Tensor | None = None) -> Tensor:
        """``V*`` of the critic now for ``policy`` (a ``FrozenPolicy``, or its table on a
        tabular env) over the ``visited`` states, else over every state (batch mode) or as
        the targets take it (the other modes)."""
        policy = self._frozen(policy)
        if visited is None and self.worst_over != "batch":
            self.worst.hold(policy, self.generator)
            return self.worst()
        worst = WorstValue(self.critic, self.env, self.sigma, self.can_terminate,
                           "all" if visited is None else "batch")
        worst.hold(policy, self.generator)
        return worst(visited)

    def _frozen(self, policy: Tensor | FrozenPolicy) -> FrozenPolicy:
        if isinstance(policy, Tensor):
            return FrozenPolicy(None, self.env, table=policy.detach())
        return policy

    def targets(self, policy: FrozenPolicy, rewards: Tensor, next_states: Tensor,
                next_actions: Tensor, terminated: Tensor, states: Tensor) -> Tensor:
        """``r + γ(1-R) Q(s',a') (1-terminated) + γR V*`` (no gradient; ``V*`` from
        ``self.worst``, held for ``policy``)."""
        with torch.no_grad():
            table = self.worst.table()
            batch = torch.cat([states, next_states]) if self.worst_over == "batch" else None
            self._last_batch = batch
            v_star = self.worst(batch, table)
            if table is not None:
                q_next = table[next_states, next_actions]
            else:
                q_next = self.critic.q_sa(self.env.observe(next_states), next_actions)
            return td_target(rewards, q_next, terminated, self.gamma, self.R, v_star)

    def run(self, policy: Tensor | FrozenPolicy, steps: int) -> dict[str, float]:
        """``steps`` robust TD updates (``T_c`` of Alg. 4) for the fixed ``policy`` (a
        ``FrozenPolicy``, or its (n, A) table on a tabular env).

        Like Alg. 3, each call draws ``a_0 ~ π(.|s_0)`` at the chains' current states. A
        truncated transition (time limit) bootstraps from the state before the reset.
        Returns ``losses/value_loss`` (mean squared TD error over the updates),
        ``transitions`` (simulated transitions), ``robust/V_star`` (the ``V*`` of the
        targets, for the critic the run ends with) and, where episodes ended, their mean
        undiscounted return and length (``charts/episodic_return``, ``.../episodic_length``;
        episodes cut by a TD restart are not counted).
        """
        policy = self._frozen(policy)
        self.worst.hold(policy, self.generator)  # memory mode: the candidates, their draws
        total = torch.zeros((), dtype=torch.float64, device=self.states.device)
        updates = 0
        sample = lambda s: policy.sample(s, self.generator)  # noqa: E731
        for step in self.collector.chains(sample, steps, self._behave, self.restart,
                                       self._restart_states,
                                       None if self.memory is None else self.memory.add):
            squared = self.update(policy, step)
            total += squared.detach()
            updates += 1
        out = {"losses/value_loss": float(total) / max(updates, 1),
               "transitions": float(steps * self.batch)}
        if updates:  # V* of the targets (the last batch's), for the critic the run ends with
            out["robust/V_star"] = float(self.worst(self._last_batch, self.worst.table()))
        returns, lengths = self.collector.take_episodes()
        if returns.numel():
            out["charts/episodic_return"] = float(returns.mean())
            out["charts/episodic_length"] = float(lengths.double().mean())
        return out

    def update(self, policy: FrozenPolicy, step: ChainStep) -> Tensor:
        """One semi-gradient step on a chain transition (or, with replay, on a batch of the
        last N); returns the mean squared TD error."""
        fit_s, fit_a, fit_r, fit_next, fit_term = (step.states, step.actions, step.rewards,
                                                   step.next_states, step.terminated)
        boot_a = step.next_actions
        if self.replay is not None:  # fit a batch of the last N transitions instead
            self.replay.add(fit_s, fit_a, fit_r, fit_next, fit_term)
            fit_s, fit_a, fit_r, fit_next, fit_term = self.replay.sample(
                self.batch, self.generator)
            boot_a = policy.sample(fit_next, self.generator)
        target = self.targets(policy, fit_r, fit_next, boot_a, fit_term, fit_s)
        # ALGO LOGIC: ζ ← ζ - β mean δ ∇Q(s,a) (semi-gradient)
        delta = self.critic.q_sa(self.env.observe(fit_s), fit_a) - target
        self.optimizer.zero_grad(set_to_none=True)
        squared = (delta * delta).mean()
        (0.5 * squared).backward()
        self.optimizer.step()
        return squared

    def _behave(self, actions: Tensor) -> Tensor:
        """The chains' behaviour: π's actions, each uniform with probability ``explore``."""
        return explore(actions, self.env, self.explore, self.generator)

    def _restart_states(self, n: int) -> Tensor:
        """Where a restarting chain goes (``restart``, exploring starts for the critic):
        ``s ~ μ`` (``restart_measure``, ρ when ``None``) on a tabular env, a uniform draw
        from the worst-state memory W elsewhere."""
        if isinstance(self.env, Enumerable):
            measure = self.env.rho if self.restart_measure is None else self.restart_measure
            return self.env.sample_states(measure, n)
        assert self.memory is not None
        W = self.memory.states
        return W[torch.randint(W.shape[0], (n,), generator=self.generator, device=W.device)]

    def state_dict(self) -> dict[str, Any]:
        """The chains' states and the critic optimiser (the critic is saved by its owner)."""
        chains = self.collector
        state = {"states": chains.states.clone(), "optimizer": self.optimizer.state_dict(),
                 "episode": chains.episode_state()}
        if self.replay is not None:
            state["replay"] = self.replay.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        chains = self.collector
        states = state["states"].to(chains.states.device)
        if states.shape != chains.states.shape:
            raise ValueError(f"saved TD chains have shape {tuple(states.shape)}, "
                             f"expected {tuple(chains.states.shape)}")
        chains.states = states
        self.optimizer.load_state_dict(state["optimizer"])
        if "episode" in state:
            chains.set_episode_state(*state["episode"])
        if self.replay is not None and "replay" in state:
            self.replay.load_state_dict(state["replay"])
