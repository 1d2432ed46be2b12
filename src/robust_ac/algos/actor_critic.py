"""The model-free robust actor-critic (paper Alg. 4; Alg. 6 its smoothed tabular form).

Each iteration: ``T_c`` batched robust TD updates of the critic for the current policy
(Alg. 3, ``robust_ac.robust_td``), ``V_t(s) = Σ_a π(a|s) Q_t(s,a)``, then one actor step
along ``g = B + κ D`` from M geometric-horizon trajectory pairs (``robust_ac.sampler``),
projected for the direct class. Only the nominal kernel is sampled. ``ac`` is the same code
trained against ``train_R = 0`` (vanilla actor-critic), ``srac`` the smoothed tabular
variant (direct policy, Q table, ``train_sigma``).
"""

from __future__ import annotations

import time
from typing import Any

import torch
from torch import Tensor

from robust_ac.algos.base import Algorithm, RunContext, register
from robust_ac.config import ConfigError
from robust_ac.critics import make_critic
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.mdp import TabularMDP, robust_q
from robust_ac.policies import Policy, make_policy
from robust_ac.robust_td import RobustTD, make_optimizer
from robust_ac.sampler import GradientSample, sample_robust_gradient

# (policy, critic) classes an algorithm uses when ``model.policy``/``model.critic`` are null
DEFAULT_MODELS: dict[str, tuple[str, str]] = {"robust_ac": ("mlp", "mlp"), "ac": ("mlp", "mlp"),
                                              "srac": ("direct", "tabular")}


def optimisation_measure(mu: str, mdp: TabularMDP, device: torch.device) -> Tensor | None:
    """The start distribution of the B trajectories: ``None`` for ``ρ`` (Alg. 4), or uniform.

    The paper (§3) optimises ``J_μ`` for a measure μ with full support and reports ``J_ρ``.
    """
    if mu == "rho":
        return None
    if mu == "uniform":
        return torch.full((mdp.n_states,), 1.0 / mdp.n_states, dtype=torch.float64,
                          device=device)
    raise ConfigError(f"invalid config: algo.mu={mu!r}; allowed: uniform or rho")


def ascent_step(policy: Policy, optimizer: torch.optim.Optimizer, grads: list[Tensor]) -> None:
    """One optimiser step along the ascent direction ``grads``, then the projection."""
    optimizer.zero_grad(set_to_none=True)
    params = [p for p in policy.parameters() if p.requires_grad]
    for p, g in zip(params, grads, strict=True):
        p.grad = -g  # the optimisers minimise; g is an ascent direction
    optimizer.step()
    policy.project_()


class RobustActorCritic(Algorithm):
    """Robust actor-critic: the critic at ``(train_R, train_sigma)``, ascent on the policy."""

    def __init__(self, ctx: RunContext, cfg: Any, model: Any) -> None:
        mdp = ctx.mdp
        self.mdp, self.cfg, self.device = mdp, cfg, torch.device(ctx.device)
        self.R, self.sigma = float(cfg.train_R), float(cfg.train_sigma)
        self.generator = ctx.generator
        default_policy, default_critic = DEFAULT_MODELS.get(cfg.name, ("mlp", "mlp"))
        with torch.random.fork_rng(devices=[]):  # module initialisation from ctx.seed only
            torch.manual_seed(ctx.seed)
            self.policy = make_policy(model.policy or default_policy, mdp.n_states,
                                      mdp.n_actions, tuple(model.policy_hidden),
                                      model.activation).to(self.device)
            self.critic = make_critic(model.critic or default_critic, mdp.n_states,
                                      mdp.n_actions, tuple(model.critic_hidden),
                                      model.activation).to(self.device)
        self.simulator = BatchedSimulator(mdp, ctx.generator, self.device)
        self.measure = optimisation_measure(cfg.mu, mdp, self.device)
        self.td = RobustTD(self.critic, self.simulator, self.R, self.sigma, cfg.critic_lr,
                           cfg.td_batch, cfg.worst_over, cfg.critic_optimizer or cfg.optimizer,
                           restart=cfg.td_restart, restart_measure=self.measure)
        self.actor_optimizer = make_optimizer(cfg.optimizer, self.policy.parameters(),
                                              cfg.actor_lr)

    def _policy_table(self) -> Tensor:
        with torch.no_grad():
            return self.policy.matrix().detach()

    def update(self, t: int) -> dict[str, float]:
        start = time.perf_counter()
        pi = self._policy_table()
        # CRITIC: T_c robust TD updates for π_t (Alg. 4 line 2)
        td = self.td.run(pi, self.cfg.critic_steps)
        with torch.no_grad():
            Q = self.critic.table().detach()
        # ACTOR: g = B + κ D from M pairs, ascent, projection (Alg. 4 lines 3-17)
        sample = sample_robust_gradient(self.policy, Q, self.simulator, self.mdp.gamma, self.R,
                                        self.sigma, self.cfg.pairs, self.generator,
                                        self.cfg.max_horizon, measure=self.measure)
        ascent_step(self.policy, self.actor_optimizer, sample.grads)
        elapsed = time.perf_counter() - start
        transitions = td["transitions"] + sample.transitions
        # DIAGNOSTICS (not timed): the critic against the exact robust Q of π_t
        exact = robust_q(self.mdp, pi.to("cpu", torch.float64), self.R, self.sigma)
        sup_error = float((Q.to("cpu", torch.float64) - exact).abs().max())
        return {"losses/value_loss": td["losses/value_loss"],
                "losses/critic_sup_error": sup_error,
                "losses/grad_norm": GradientSample.norm(sample.grads),
                "robust/B_norm": GradientSample.norm(sample.B),
                "robust/D_norm": GradientSample.norm(sample.D),
                "robust/kappa": sample.kappa,
                "charts/SPS": transitions / max(elapsed, 1e-9)}

    def policy_matrix(self) -> Tensor:
        return self._policy_table().to("cpu", torch.float64).clone()

    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict(), "critic": self.critic.state_dict(),
                "actor_optimizer": self.actor_optimizer.state_dict(), "td": self.td.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.td.load_state_dict(state["td"])


@register("robust_ac", "ac", "srac")
def make_actor_critic(ctx: RunContext, cfg: Any, model: Any) -> RobustActorCritic:
    """``robust_ac`` (Alg. 4), ``ac`` (``train_R = 0``) and ``srac`` (Alg. 6)."""
    return RobustActorCritic(ctx, cfg, model)
