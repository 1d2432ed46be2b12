"""The model-free robust actor-critic (paper Alg. 4; Alg. 6 its smoothed tabular form).

Each iteration: ``T_c`` batched robust TD updates of the critic for the current policy
(Alg. 3, ``robust_ac.robust_td``), ``V_t(s) = Σ_a π(a|s) Q_t(s,a)``, then one actor step
along ``g = B + κ D`` from M geometric-horizon trajectory pairs (``robust_ac.sampler``),
projected for the direct class. Only the nominal kernel is sampled. ``ac`` is the same code
trained against ``train_R = 0`` (vanilla actor-critic), ``srac`` the smoothed tabular
variant (direct policy, Q table, ``train_sigma``). ``ActorCriticLearner`` is that iteration,
written once; RARL runs one per player.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import torch
from torch import Tensor

from robust_ac.actions import (
    FrozenPolicy,
    action_space,
    critic_table,
    is_tabular,
    policy_table,
)
from robust_ac.algos.base import Algorithm
from robust_ac.collector import Collector
from robust_ac.config import ActorCriticConfig
from robust_ac.critics import Critic, make_critic
from robust_ac.envs.protocol import BatchedEnv, Enumerable, obs_dim
from robust_ac.nets import scale_policy_head
from robust_ac.optim import make_optimizer
from robust_ac.policies import Policy, SquashedGaussianPolicy, make_policy
from robust_ac.robust_td import RobustTD
from robust_ac.sampler import GradientSample, sample_robust_gradient
from robust_ac.surrogates import policy_entropy
from robust_ac.targets import split_discount, state_values
from robust_ac.worst_states import WorstStateMemory


def optimisation_measure(mu: str, env: BatchedEnv) -> Tensor | None:
    """The start distribution of the B trajectories on a tabular env: ``None`` for ``ρ``
    (Alg. 4), or uniform over its states. Elsewhere there is no uniform measure: ``None``,
    and ``ActorCriticLearner`` draws the starts of ``mu=uniform`` from the TD chains' current
    states (the states the policy visits), those of ``mu=rho`` from ``ρ``.

    The paper (§3) optimises ``J_μ`` for a measure μ with full support and reports ``J_ρ``.
    """
    if mu not in ("uniform", "rho"):
        raise ValueError(f"mu must be uniform or rho, got {mu!r}")
    if mu == "rho" or not isinstance(env, Enumerable):
        return None
    return torch.full((env.n_states,), 1.0 / env.n_states, dtype=torch.float64,
                      device=env.device)


def worst_over(choice: str, env: BatchedEnv) -> str:
    """Resolve ``algo.worst_over``: ``auto`` is ``all`` on a tabular env, ``memory`` elsewhere."""
    if choice == "auto":
        return "all" if is_tabular(env) else "memory"
    return choice


def ascent_step(policy: Policy, optimizer: torch.optim.Optimizer, grads: list[Tensor]) -> None:
    """One optimiser step along the ascent direction ``grads``, then the projection."""
    optimizer.zero_grad(set_to_none=True)
    params = [p for p in policy.parameters() if p.requires_grad]
    for p, g in zip(params, grads, strict=True):
        p.grad = -g  # the optimisers minimise; g is an ascent direction
    optimizer.step()
    policy.project_()


def build_modules(env: BatchedEnv, model: Any, seed: int,
                  n_actions: int | None = None) -> tuple[Policy, Critic]:
    """The policy and critic of ``model`` for ``env`` (``n_actions`` outputs; default: the
    env's), initialised from ``seed`` only."""
    import gymnasium as gym

    index_input = isinstance(env.observation_space, gym.spaces.Discrete)
    n_in = obs_dim(env.observation_space)
    space = action_space(env.action_space)
    box = space.box  # continuous actions: Gaussian policy, Q(s, a)
    if space.continuous or n_actions is None:
        n_actions = space.n
    dtype = getattr(torch, str(model.get("dtype", "float64")))  # model.dtype: float32 | float64
    with torch.random.fork_rng(devices=[]):  # module initialisation from the seed only
        torch.manual_seed(seed)
        policy = make_policy(model.policy, n_in, n_actions,
                             tuple(model.policy_hidden), model.activation, dtype,
                             index_input=index_input, box=box,
                             gaussian_mean=model.gaussian_mean).to(env.device)
        if isinstance(policy, SquashedGaussianPolicy):
            raise ValueError("model.gaussian_mean=squashed is SAC's policy (algo=sac or "
                             "robust_sac); the actor-critic's Gaussian mean is linear or tanh")
        scale_policy_head(policy, float(model.policy_head_scale))
        critic = make_critic(model.critic, n_in, n_actions,
                             tuple(model.critic_hidden), model.activation, dtype,
                             index_input=index_input, continuous=box is not None
                             ).to(env.device)
    return policy, critic


VALUE_SCALE_STEPS = 32  # transitions per TD chain that set the critic's units (value_scale)


def set_value_scale(critic: Critic, env: BatchedEnv, policy: Policy, states: Tensor,
                    steps: int = VALUE_SCALE_STEPS, R: float = 0.0) -> tuple[float, float]:
    """Put a network critic in the units of the returns: ``Q = m/(1-γ) + s/(1-γ) MLP``,
    ``m`` and ``s`` the mean and root mean square of the rewards of ``steps`` transitions
    of the initial policy from ``states`` (a Q table starts at ``m/(1-γ)``). The fitted
    ``Q^π`` is unchanged; what changes is how far one optimiser step moves it (values of
    order ``r/(1-γ)`` from an MLP initialised near 0 otherwise take hundreds of steps).
    Where the env can terminate and those rewards are all ``>= 0`` (CartPole), nature's
    worst outcome is ⊥ (V* = 0), the robust Q at radius ``R`` is the nominal Q at discount
    γ(1-R) (docs/method.md §5), and the horizon ``1/(1-γ)`` becomes ``1/(1-γ(1-R))``.
    Returns ``(shift, scale)``."""
    frozen = FrozenPolicy(policy, env)

    def act(s: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        a = frozen.sample(s, env.generator)
        return a, a, torch.zeros(a.shape[0], dtype=torch.float64, device=a.device)

    with torch.no_grad():
        rollout = Collector(env, states.shape[0], env.generator, states.clone()).rollout(
            act, steps)
    r = rollout.rewards.to(torch.float64).reshape(-1)
    mean, rms = float(r.mean()), float(r.square().mean().sqrt())
    discount = env.gamma
    if R > 0.0 and env.can_terminate and float(r.min()) >= 0.0:
        discount = split_discount(env.gamma, R)[1]
    horizon = 1.0 / (1.0 - discount)
    shift, scale = mean * horizon, max(rms, 1e-8) * horizon
    output = getattr(critic, "output", None)
    if output is not None:
        output.set(shift, scale)
    else:
        values = getattr(critic, "values", None)
        assert values is not None, f"{type(critic).__name__} has neither output nor values"
        with torch.no_grad():
            values.fill_(shift)
    return shift, scale


class ActorCriticLearner:
    """One iteration of Alg. 4 for one policy on one env: ``T_c`` robust TD updates of the
    critic for π_t, then one actor ascent step along ``g = B + κ D``."""

    def __init__(self, policy: Policy, critic: Critic, env: BatchedEnv, cfg: ActorCriticConfig,
                 R: float,
                 sigma: float, actor_lr: float, critic_lr: float) -> None:
        self.policy, self.critic, self.env, self.cfg = policy, critic, env, cfg
        self.R, self.sigma = float(R), float(sigma)
        self.measure = optimisation_measure(cfg.mu, env)
        continuous = bool(getattr(policy, "continuous", False))
        if (cfg.actor_step, continuous) in (("natural", True), ("mirror", True),
                                            ("pathwise", False)):
            raise ValueError(f"actor_step={cfg.actor_step} needs "
                             f"{'discrete' if continuous else 'continuous'} actions")
        mode = worst_over(cfg.worst_over, env)
        self.memory: WorstStateMemory | None = None
        if mode == "memory":
            self.memory = WorstStateMemory(env, cfg.memory_size, env.generator)
        self.td = RobustTD(critic, env, self.R, self.sigma, critic_lr, cfg.td_batch, mode,
                           cfg.critic_optimizer or cfg.optimizer, restart=cfg.td_restart,
                           restart_measure=self.measure, memory=self.memory,
                           explore=cfg.td_explore, replay=cfg.td_replay)
        if cfg.value_scale == "auto":
            set_value_scale(critic, env, policy, self.td.states, R=self.R)
        self.actor_lr, self.critic_lr = float(actor_lr), float(critic_lr)
        self.optimizer = make_optimizer(cfg.optimizer, policy.parameters(), actor_lr)
        self.fitted: dict[str, Tensor] = {}  # the last iteration's π_t and Q_t (tabular)

    def _value(self, states: Tensor) -> Tensor:
        return state_values(self.policy, self.critic, self.env.observe(states),
                            self.env.generator)

    def anneal(self, t: int) -> None:
        """The steps at iteration ``t``: ``lr`` (schedule ``constant``) or
        ``lr (1 - t/iterations)`` (``linear``, as RL Zoo's ``lin_`` schedules), for the actor
        (``lr_schedule``) and the critic (``critic_lr_schedule``)."""
        frac = max(0.0, 1.0 - t / max(self.cfg.iterations, 1))
        for schedule, optimizer, lr in (
                (self.cfg.lr_schedule, self.optimizer, self.actor_lr),
                (self.cfg.critic_lr_schedule, self.td.optimizer, self.critic_lr)):
            if schedule == "linear":
                for group in optimizer.param_groups:
                    group["lr"] = lr * frac

    def iteration(self) -> tuple[dict[str, float], GradientSample]:
        """Critic, then actor; returns the TD statistics and the gradient sample."""
        frozen = FrozenPolicy(self.policy, self.env)
        previous = self._critic_snapshot(frozen)
        # CRITIC: T_c robust TD updates for π_t (Alg. 4 line 2)
        td = self.td.run(frozen, self.cfg.critic_steps)
        # ACTOR: g = B + κ D from M pairs, ascent, projection (Alg. 4 lines 3-17)
        worst: tuple[Tensor, Tensor] | None = None
        Q: Any
        if frozen.table is not None and self.memory is None:
            with torch.no_grad():
                Q = critic_table(self.critic, self.env).detach()
            self.fitted = {"critic": Q, "critic_policy": frozen.table}
        else:
            assert self.memory is not None
            self.memory.refresh(self._value)
            W = self.memory.states
            with torch.no_grad():
                worst = (W, self._value(W))

            critic, observe = self.critic, self.env.observe
            if critic.continuous:
                def Q(states: Tensor, actions: Tensor) -> Tensor:
                    return critic.q_sa(observe(states), actions)
            else:
                def Q(states: Tensor) -> Tensor:
                    return critic.q(observe(states))
        starts = None
        if self.cfg.mu == "uniform" and self.measure is None:  # no state table: μ = visited
            chains = self.td.states
            pick = torch.randint(chains.shape[0], (self.cfg.pairs,),
                                 generator=self.env.generator, device=chains.device)
            starts = chains[pick]
        sample = sample_robust_gradient(self.policy, Q, self.env, self.env.gamma, self.R,
                                        self.sigma, self.cfg.pairs, self.env.generator,
                                        self.cfg.max_horizon, measure=self.measure,
                                        worst=worst, frozen=frozen, starts=starts,
                                        natural=self.cfg.actor_step == "natural",
                                        pathwise=self.cfg.actor_step == "pathwise",
                                        mirror=self.cfg.mirror_eta
                                        if self.cfg.actor_step == "mirror" else 0.0,
                                        clip=self.cfg.clip_range
                                        if self.cfg.actor_step == "clipped" else 0.0,
                                        vine=self.cfg.vine_horizon,
                                        ent_coef=self.cfg.ent_coef,
                                        mirror_fit=self.cfg.mirror_fit,
                                        mirror_mix=self.cfg.mirror_mix,
                                        q_previous=previous)
        ascent_step(self.policy, self.optimizer, sample.grads)
        for _ in range(self.cfg.actor_steps - 1):  # further steps on the same ends
            assert sample.again is not None
            ascent_step(self.policy, self.optimizer, sample.again())
        return td, sample

    def _critic_snapshot(self, frozen: FrozenPolicy) -> Any:
        """The critic before this iteration's TD updates, as the sampler reads it (a Q table,
        or a function of the states), for ``mirror_fit=gated``; ``None`` otherwise."""
        if self.cfg.actor_step != "mirror" or self.cfg.mirror_fit != "gated":
            return None
        with torch.no_grad():
            if frozen.table is not None and self.memory is None:
                return critic_table(self.critic, self.env).detach().clone()
        previous, observe = copy.deepcopy(self.critic), self.env.observe

        def q_previous(states: Tensor) -> Tensor:
            return previous.q(observe(states))
        return q_previous

    def worst_state(self) -> tuple[Tensor, float] | None:
        """The worst member of W and its value (memory mode only)."""
        if self.memory is None:
            return None
        W = self.memory.states
        with torch.no_grad():
            V = self._value(W)
        i = int(V.argmin())
        return W[i], float(V[i])

    def state_dict(self) -> dict[str, Any]:
        state = {"policy": self.policy.state_dict(), "critic": self.critic.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "td": self.td.state_dict()}
        if self.memory is not None:
            state["memory"] = self.memory.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.td.load_state_dict(state["td"])
        if self.memory is not None and "memory" in state:
            self.memory.load_state_dict(state["memory"])


class RobustActorCritic(Algorithm):
    """Robust actor-critic: the critic at ``(train_R, train_sigma)``, ascent on the policy."""

    def __init__(self, env: BatchedEnv, cfg: ActorCriticConfig, model: Any, seed: int) -> None:
        self.env, self.cfg = env, cfg
        self.R, self.sigma = cfg.train_R, cfg.train_sigma
        self.policy, self.critic = build_modules(env, model, seed)
        self.learner = ActorCriticLearner(self.policy, self.critic, env, cfg, self.R,
                                          self.sigma, cfg.actor_lr, cfg.critic_lr)
        self.td = self.learner.td
        self.actor_optimizer = self.learner.optimizer

    def worst_states(self) -> Tensor | None:
        memory = self.learner.memory
        return None if memory is None else memory.states

    def update(self, t: int) -> dict[str, float]:
        start = time.perf_counter()
        self.learner.anneal(t)
        td, sample = self.learner.iteration()
        elapsed = time.perf_counter() - start
        transitions = td["transitions"] + sample.transitions
        metrics = {"losses/value_loss": td["losses/value_loss"],
                   "losses/grad_norm": GradientSample.norm(sample.grads),
                   "robust/B_norm": GradientSample.norm(sample.B),
                   "robust/D_norm": GradientSample.norm(sample.D),
                   "robust/kappa": sample.kappa,
                   "losses/entropy": self._entropy(),
                   "charts/SPS": transitions / max(elapsed, 1e-9),
                   "charts/env_steps": transitions}
        metrics.update({k: v for k, v in td.items() if k.startswith("charts/")})
        worst = self.learner.worst_state()
        if worst is not None:  # the worst-state memory (envs without a state table)
            assert self.learner.memory is not None
            metrics["robust/V_star"] = td["robust/V_star"]  # the targets' (⊥ included)
            metrics["robust/memory_size"] = float(len(self.learner.memory))
            obs = self.env.observe(worst[0][None])[0].reshape(-1)
            metrics.update({f"robust/worst_obs_{i}": float(x) for i, x in enumerate(obs)})
        return metrics

    def _entropy(self) -> float:
        """The mean entropy of π_θ at the TD chains' states (the states the learner visits;
        CleanRL's ``losses/entropy``): a policy collapsing onto one action shows here."""
        with torch.no_grad():
            return float(policy_entropy(self.policy, self.env.observe(self.td.states)).mean())

    def tables(self) -> dict[str, Tensor]:
        if not is_tabular(self.env):
            return {}
        with torch.no_grad():
            table = policy_table(self.policy, self.env).detach()
        out = {"policy": table.to("cpu", torch.float64).clone()}
        out.update({k: v.to("cpu", torch.float64) for k, v in self.learner.fitted.items()})
        return out

    def state_dict(self) -> dict[str, Any]:
        return self.learner.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.learner.load_state_dict(state)
