"""RARL (Pinto et al. 2017) as the paper adapts it to R-contamination (§7.4): a baseline.

Two players share the environment. The agent picks ``a ~ π(.|s)``, the adversary picks a
state ``b ~ ν(.|s)`` (its action space is the state space); with probability ``R``
(``train_R``) the environment moves to ``b``, otherwise it follows the nominal kernel
``p(.|s,a)`` (``BatchedSimulator.step`` with ``adversary_states``, batched). The agent
maximises the reward, the adversary minimises it (docs/method.md §1). They are trained
alternately, each with the project's VANILLA actor-critic (robust TD at R = 0, the
geometric-horizon sampler at R = 0), on the environment the other player's current policy
induces:

* agent phase (``agent_steps`` AC iterations, ν fixed): the agent's env is the two-player env
  with the adversary's actions sampled from ν;
* adversary phase (``adversary_steps`` AC iterations, π fixed): the adversary's env has
  actions ``b`` in S, reward ``-r(s, a)`` with ``a ~ π(.|s)``, and the same two-player step.

The adversary's best response to a fixed π is the worst case of the R-contamination set:
jump to ``argmin_s V^π_R(s)`` from every state; ``rarl/adversary_on_worst`` logs how much
mass ν puts there. Only the agent's policy is scored: the trainer evaluates ``π`` exactly at
the run's R, like every other algorithm. Networks as robust_ac (MLP policy 15, critic 20);
the adversary's policy and critic have ``n_states`` outputs. The state-choosing adversary
needs a tabular env (``TwoPlayerEnv``).
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, policy_table
from robust_ac.algos.actor_critic import ActorCriticLearner, build_modules
from robust_ac.algos.base import Algorithm
from robust_ac.config import RARLConfig
from robust_ac.envs.protocol import BatchedEnv, Transition, TwoPlayerEnv
from robust_ac.sampler import GradientSample


class TwoPlayerView:
    """The two-player environment seen by one player, the other's policy held fixed: a
    tabular ``BatchedEnv`` (and ``Enumerable``) over the base env's states.

    ``role="agent"``: actions are the agent's, the adversary's states are drawn from the
    fixed table. ``role="adversary"``: actions are target states, the agent's actions are
    drawn from the fixed table and the reward is ``-r``.
    """

    def __init__(self, base: TwoPlayerEnv, R: float, role: str) -> None:
        if role not in ("agent", "adversary"):
            raise ValueError(f"role must be agent or adversary, got {role!r}")
        self.base, self.R, self.role = base, float(R), role
        self.gamma, self.can_terminate = base.gamma, base.can_terminate
        self.generator, self.device = base.generator, base.device
        self.n_states, self.rho = base.n_states, base.rho
        self.observation_space = base.observation_space
        self.action_space: gym.Space = (base.action_space if role == "agent"
                                        else gym.spaces.Discrete(base.n_states))
        self._other: FrozenPolicy | None = None  # the other player's policy

    def hold(self, other_policy: Tensor) -> None:
        """Fix the other player's policy table (n, ·) for the coming phase."""
        self._other = FrozenPolicy(None, self.base, table=other_policy.detach())

    def reset(self, size: int) -> Tensor:
        return self.base.reset(size)

    def all_states(self) -> Tensor:
        return self.base.all_states()

    def sample_states(self, weights: Tensor, size: int) -> Tensor:
        return self.base.sample_states(weights, size)

    def observe(self, states: Tensor) -> Tensor:
        return self.base.observe(states)

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        if self._other is None:
            raise RuntimeError("hold() the other player's policy before stepping")
        other = self._other.sample(states, self.generator)
        if self.role == "agent":
            return self.base.step(states, actions, adversary_states=other,
                                  adversary_prob=self.R)
        step = self.base.step(states, other, adversary_states=actions, adversary_prob=self.R)
        return step._replace(rewards=-step.rewards)


class RARL(Algorithm):
    """Alternating vanilla actor-critic for the agent and the state-choosing adversary."""

    def __init__(self, env: BatchedEnv, cfg: RARLConfig, model: Any, seed: int) -> None:
        if not isinstance(env, TwoPlayerEnv):
            raise ValueError("rarl's adversary chooses the next state: it needs a tabular env")
        self.env, self.cfg, self.R = env, cfg, cfg.train_R
        self.agent_view = TwoPlayerView(env, self.R, "agent")
        self.adversary_view = TwoPlayerView(env, self.R, "adversary")
        agent_pi, agent_q = build_modules(env, model, seed)
        adv_pi, adv_q = build_modules(env, model, seed + 1_000_003, env.n_states)
        self.policy = agent_pi
        adv_actor_lr = cfg.adversary_actor_lr if cfg.adversary_actor_lr is not None \
            else cfg.actor_lr
        adv_critic_lr = cfg.adversary_critic_lr if cfg.adversary_critic_lr is not None \
            else cfg.critic_lr
        # both players are vanilla: robust TD at R = 0 (its γR V* term vanishes), the
        # sampler at R = 0, on the two-player env, with robust_ac's options
        inf = float("inf")
        self.agent = ActorCriticLearner(agent_pi, agent_q, self.agent_view, cfg, 0.0, inf,
                                        cfg.actor_lr, cfg.critic_lr)
        self.adversary = ActorCriticLearner(adv_pi, adv_q, self.adversary_view, cfg, 0.0, inf,
                                            adv_actor_lr, adv_critic_lr)

    @staticmethod
    def _table(learner: ActorCriticLearner) -> Tensor:
        with torch.no_grad():
            return policy_table(learner.policy, learner.env).detach()

    def update(self, t: int) -> dict[str, float]:
        start = time.perf_counter()
        transitions = 0.0
        agent_stats: tuple[dict[str, float], GradientSample] | None = None
        adv_stats: tuple[dict[str, float], GradientSample] | None = None
        self.agent.anneal(t)
        self.adversary.anneal(t)
        # AGENT PHASE: the adversary's ν held fixed
        self.agent_view.hold(self._table(self.adversary))
        for _ in range(self.cfg.agent_steps):
            agent_stats = self.agent.iteration()
            transitions += agent_stats[0]["transitions"] + agent_stats[1].transitions
        # ADVERSARY PHASE: the agent's π held fixed; the adversary ascends on -r
        self.adversary_view.hold(self._table(self.agent))
        for _ in range(self.cfg.adversary_steps):
            adv_stats = self.adversary.iteration()
            transitions += adv_stats[0]["transitions"] + adv_stats[1].transitions
        elapsed = time.perf_counter() - start
        assert agent_stats is not None and adv_stats is not None
        return {"losses/value_loss": agent_stats[0]["losses/value_loss"],
                "losses/grad_norm": GradientSample.norm(agent_stats[1].grads),
                "losses/adversary_value_loss": adv_stats[0]["losses/value_loss"],
                "losses/adversary_grad_norm": GradientSample.norm(adv_stats[1].grads),
                "charts/SPS": transitions / max(elapsed, 1e-9),
                "charts/env_steps": transitions}

    def adversary_matrix(self) -> Tensor:
        """The adversary's policy ``ν(b|s)`` (n, n), float64 on the CPU."""
        return self._table(self.adversary).to("cpu", torch.float64).clone()

    def tables(self) -> dict[str, Tensor]:
        return {"policy": self._table(self.agent).to("cpu", torch.float64).clone(),
                "adversary": self.adversary_matrix()}

    def state_dict(self) -> dict[str, Any]:
        return {"agent": self.agent.state_dict(), "adversary": self.adversary.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        self.adversary.load_state_dict(state["adversary"])
