"""RARL (Pinto et al. 2017) as the paper adapts it to R-contamination (§7.4): a baseline.

Two players share the environment. The agent picks ``a ~ π(.|s)``, the adversary picks a
state ``b ~ ν(.|s)`` (its action space is the state space); with probability ``R``
(``train_R``) the environment moves to ``b``, otherwise it follows the nominal kernel
``p(.|s,a)`` (``BatchedSimulator.step`` with ``adversary_states``, batched). The agent
maximises the reward, the adversary minimises it (DESIGN.md §1). They are trained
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
the adversary's policy and critic have ``n_states`` outputs.
"""

from __future__ import annotations

import time
from typing import Any

import torch
from torch import Tensor

from robust_ac.algos.actor_critic import ascent_step, optimisation_measure
from robust_ac.algos.base import Algorithm, RunContext, register
from robust_ac.critics import Critic, make_critic
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.mdp import TabularMDP, robust_value
from robust_ac.policies import Policy, make_policy
from robust_ac.robust_td import RobustTD, make_optimizer
from robust_ac.sampler import GradientSample, action_table, sample_actions, sample_robust_gradient


class TwoPlayerView:
    """The two-player environment seen by one player, the other's policy held fixed.

    It offers what ``RobustTD`` and ``sample_robust_gradient`` use of a ``BatchedSimulator``
    (``mdp`` for ``gamma`` and ``can_terminate``, ``generator``, ``reset``,
    ``sample_states``, ``step``). ``role="agent"``: actions are the agent's, the adversary's
    states are drawn from the fixed table. ``role="adversary"``: actions are target states,
    the agent's actions are drawn from the fixed table and the reward is ``-r``.
    """

    def __init__(self, base: BatchedSimulator, R: float, role: str) -> None:
        if role not in ("agent", "adversary"):
            raise ValueError(f"role must be agent or adversary, got {role!r}")
        self.base, self.R, self.role = base, float(R), role
        self.mdp: TabularMDP = base.mdp
        self.generator = base.generator
        self._other: Tensor | None = None  # cumulative table of the other player's policy

    def hold(self, other_policy: Tensor) -> None:
        """Fix the other player's policy table (n, ·) for the coming phase."""
        self._other = action_table(other_policy.detach())

    def reset(self, size: int) -> Tensor:
        return self.base.reset(size)

    def sample_states(self, weights: Tensor, size: int) -> Tensor:
        return self.base.sample_states(weights, size)

    def step(self, states: Tensor, actions: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if self._other is None:
            raise RuntimeError("hold() the other player's policy before stepping")
        other = sample_actions(self._other, states, self.generator)
        if self.role == "agent":
            return self.base.step(states, actions, adversary_states=other,
                                  adversary_prob=self.R)
        nxt, reward, terminated = self.base.step(states, other, adversary_states=actions,
                                                 adversary_prob=self.R)
        return nxt, -reward, terminated


class Player:
    """One player's vanilla actor-critic: its policy, critic, TD loop and actor optimiser,
    one ``step`` being ``RobustActorCritic.update`` at R = 0 on the player's view."""

    def __init__(self, policy: Policy, critic: Critic, view: TwoPlayerView, cfg: Any,
                 actor_lr: float, critic_lr: float, measure: Tensor | None) -> None:
        self.policy, self.critic, self.view, self.cfg = policy, critic, view, cfg
        self.measure = measure  # s_0 of the B trajectories and TD restarts (None: ρ)
        # vanilla: robust TD at R = 0 (its γR V* term vanishes) on the two-player env, with
        # the same options as robust_ac's critic
        self.td = RobustTD(critic, view, 0.0, float("inf"), critic_lr, cfg.td_batch,
                           cfg.worst_over, cfg.critic_optimizer or cfg.optimizer,
                           restart=cfg.td_restart, restart_measure=measure)
        self.optimizer = make_optimizer(cfg.optimizer, policy.parameters(), actor_lr)

    def table(self) -> Tensor:
        with torch.no_grad():
            return self.policy.matrix().detach()

    def step(self) -> dict[str, float]:
        """One AC iteration (Alg. 4 at R = 0): T_c TD updates, then one actor ascent step."""
        pi = self.table()
        td = self.td.run(pi, self.cfg.critic_steps)
        with torch.no_grad():
            Q = self.critic.table().detach()
        sample = sample_robust_gradient(self.policy, Q, self.view, self.view.mdp.gamma, 0.0,
                                        float("inf"), self.cfg.pairs, self.view.generator,
                                        self.cfg.max_horizon, measure=self.measure)
        ascent_step(self.policy, self.optimizer, sample.grads)
        return {"value_loss": td["losses/value_loss"],
                "grad_norm": GradientSample.norm(sample.grads),
                "transitions": td["transitions"] + sample.transitions}

    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict(), "critic": self.critic.state_dict(),
                "optimizer": self.optimizer.state_dict(), "td": self.td.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.td.load_state_dict(state["td"])


class RARL(Algorithm):
    """Alternating vanilla actor-critic for the agent and the state-choosing adversary."""

    def __init__(self, ctx: RunContext, cfg: Any, model: Any) -> None:
        mdp = ctx.mdp
        self.mdp, self.cfg, self.R = mdp, cfg, float(cfg.train_R)
        device = torch.device(ctx.device)
        n, A = mdp.n_states, mdp.n_actions
        policy_kind, critic_kind = model.policy or "mlp", model.critic or "mlp"
        hidden_pi, hidden_q = tuple(model.policy_hidden), tuple(model.critic_hidden)

        def modules(n_out: int, seed: int) -> tuple[Policy, Critic]:
            with torch.random.fork_rng(devices=[]):  # initialisation from ctx.seed only
                torch.manual_seed(seed)
                pol = make_policy(policy_kind, n, n_out, hidden_pi, model.activation)
                crit = make_critic(critic_kind, n, n_out, hidden_q, model.activation)
            return pol.to(device), crit.to(device)

        base = BatchedSimulator(mdp, ctx.generator, device)
        self.agent_view = TwoPlayerView(base, self.R, "agent")
        self.adversary_view = TwoPlayerView(base, self.R, "adversary")
        agent_pi, agent_q = modules(A, ctx.seed)
        adv_pi, adv_q = modules(n, ctx.seed + 1_000_003)
        adv_actor_lr = cfg.adversary_actor_lr if cfg.adversary_actor_lr is not None \
            else cfg.actor_lr
        adv_critic_lr = cfg.adversary_critic_lr if cfg.adversary_critic_lr is not None \
            else cfg.critic_lr
        measure = optimisation_measure(cfg.mu, mdp, device)  # both players share S
        self.agent = Player(agent_pi, agent_q, self.agent_view, cfg, cfg.actor_lr,
                            cfg.critic_lr, measure)
        self.adversary = Player(adv_pi, adv_q, self.adversary_view, cfg, adv_actor_lr,
                                adv_critic_lr, measure)

    def update(self, t: int) -> dict[str, float]:
        start = time.perf_counter()
        transitions = 0.0
        agent_stats: dict[str, float] = {}
        adv_stats: dict[str, float] = {}
        # AGENT PHASE: the adversary's ν held fixed
        self.agent_view.hold(self.adversary.table())
        for _ in range(int(self.cfg.agent_steps)):
            agent_stats = self.agent.step()
            transitions += agent_stats["transitions"]
        # ADVERSARY PHASE: the agent's π held fixed; the adversary ascends on -r
        self.adversary_view.hold(self.agent.table())
        for _ in range(int(self.cfg.adversary_steps)):
            adv_stats = self.adversary.step()
            transitions += adv_stats["transitions"]
        elapsed = time.perf_counter() - start
        return {"losses/value_loss": agent_stats["value_loss"],
                "losses/grad_norm": agent_stats["grad_norm"],
                "losses/adversary_value_loss": adv_stats["value_loss"],
                "losses/adversary_grad_norm": adv_stats["grad_norm"],
                "rarl/adversary_on_worst": self.adversary_on_worst(),
                "charts/SPS": transitions / max(elapsed, 1e-9)}

    def adversary_on_worst(self) -> float:
        """Mean over states of ν(s_worst | s), ``s_worst = argmin_s V^π_R(s)`` (exact, at the
        training radius): 1 when the adversary plays the R-contamination worst case."""
        pi = self.agent.table().to("cpu", torch.float64)
        worst = int(robust_value(self.mdp, pi, self.R).argmin())
        return float(self.adversary.table()[:, worst].mean())

    def adversary_matrix(self) -> Tensor:
        """The adversary's policy ``ν(b|s)`` (n, n), float64 on the CPU."""
        return self.adversary.table().to("cpu", torch.float64).clone()

    def policy_matrix(self) -> Tensor:
        return self.agent.table().to("cpu", torch.float64).clone()

    def state_dict(self) -> dict[str, Any]:
        return {"agent": self.agent.state_dict(), "adversary": self.adversary.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        self.adversary.load_state_dict(state["adversary"])


@register("rarl")
def make_rarl(ctx: RunContext, cfg: Any, model: Any) -> RARL:
    """``rarl``: the RARL baseline of paper §7.4 (trains against ``train_R``)."""
    return RARL(ctx, cfg, model)
