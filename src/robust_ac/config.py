"""Typed config schemas and their range checks. The values live only in the YAML files.

``configs/`` holds every value (one source of truth); these dataclasses say which keys each
node has and of what type (every field is ``MISSING`` here). ``robust_ac.build.validate``
merges a composed config into its schemas (the env's by ``env.kind``, the algorithm's by
``algo.name``), so an unknown key or a wrongly typed value is rejected, then calls each
schema's ``check``, which raises ``ConfigError`` naming the key, the value and what is
allowed. The env schemas live in ``robust_ac.config_envs`` and the checks in
``robust_ac.config_checks``; both are re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from robust_ac.config_checks import (
    ENV_FAMILIES,
    NET_DTYPES,
    check,
    check_choice,
    check_families,
    check_positive,
    check_seed,
    check_sigma,
    check_unit,
    fail,
    is_number,
)
from robust_ac.config_envs import (
    ENV_SCHEMAS,
    MOVED_KEYS,
    ClassicConfig,
    EnvConfig,
    GarnetConfig,
    GymConfig,
    MujocoConfig,
    NpzConfig,
    ToyTextConfig,
    moved,
)
from robust_ac.errors import ConfigError

__all__ = [
    "ENV_FAMILIES", "ENV_SCHEMAS", "MOVED_KEYS", "NET_DTYPES", "STOP_METRICS",
    "ActorCriticConfig", "AlgoConfig", "ClassicConfig", "Config", "ConfigError", "EnvConfig",
    "EvalConfig", "GarnetConfig", "GymConfig", "ModelConfig", "MujocoConfig", "NpzConfig",
    "PPOConfig", "RARLConfig", "RPGConfig", "SACConfig", "ToyTextConfig", "check",
    "check_choice", "check_families", "check_positive", "check_seed", "check_sigma",
    "check_unit", "fail", "is_number", "moved", "parse_stop_at",
]


# ----------------------------------------------------------------------------------- models
@dataclass
class ModelConfig:
    """Policy and critic classes and sizes; ``families`` holds the values per env family
    (``env.family``) that the other keys read."""

    families: dict[str, Any] = field(default_factory=dict)
    policy: str = MISSING  # direct | softmax | mlp
    critic: str = MISSING  # tabular | mlp
    policy_hidden: list[int] = MISSING
    critic_hidden: list[int] = MISSING
    activation: str = MISSING
    policy_head_scale: float = MISSING  # the MLP policy's output layer at init: x scale, bias 0
    gaussian_mean: str = MISSING  # Box actions: linear | tanh (mean in the Box) | squashed (SAC)
    dtype: str = MISSING  # the policy's and critic's parameters: float32 | float64

    def check(self) -> None:
        check_families("model.", self.families, ModelConfig)
        check_choice("model.policy", self.policy, ("direct", "softmax", "mlp"))
        check_choice("model.gaussian_mean", self.gaussian_mean, ("linear", "tanh", "squashed"))
        check_choice("model.dtype", self.dtype, NET_DTYPES)
        check(is_number(self.policy_head_scale) and 0.0 < self.policy_head_scale <= 1.0,
              "model.policy_head_scale", self.policy_head_scale, "a number in (0, 1]")
        check_choice("model.critic", self.critic, ("tabular", "mlp"))
        for key in ("policy_hidden", "critic_hidden"):
            sizes = list(getattr(self, key))
            check(all(isinstance(h, int) and h > 0 for h in sizes), f"model.{key}", sizes,
                  "a list of positive layer sizes")
        check_choice("model.activation", self.activation, ("tanh", "relu", "elu", "sigmoid"))


# ------------------------------------------------------------------------------- algorithms
@dataclass
class AlgoConfig:
    """Fields every algorithm has. ``train_R``/``train_sigma`` say what it trains against;
    the run's top-level ``R`` is always the radius it is *evaluated* at. ``families`` holds
    the values per env family (``env.family``) that the other keys read (empty: none)."""

    families: dict[str, Any] = field(default_factory=dict)
    name: str = MISSING
    train_R: float = MISSING
    train_sigma: float = MISSING
    iterations: int = MISSING  # the default budget when the top-level ``iterations`` is null

    def check(self) -> None:
        check_families("algo.", self.families, type(self))
        check_unit("algo.train_R", self.train_R)
        check_sigma("algo.train_sigma", self.train_sigma)
        check_positive("algo.iterations", self.iterations)


@dataclass
class RPGConfig(AlgoConfig):
    """Algorithms 1 and 2: exact (smoothed) robust policy (sub)gradient ascent."""

    lr: float = MISSING
    schedule: str = MISSING  # constant | robbins_monro
    rm_exponent: float = MISSING  # robbins_monro: lr_t = lr / (t + 1) ** rm_exponent
    mu: str = MISSING  # optimisation measure: uniform | rho
    step: str = MISSING  # pmd (scale-free policy mirror descent) | paper (Alg. 1: θ + lr ∇J)
    eta: float = MISSING  # pmd: the step on the normalized advantage (dimensionless)

    def check(self) -> None:
        super().check()
        check_positive("algo.lr", self.lr)
        check_choice("algo.step", self.step, ("pmd", "paper"))
        check_positive("algo.eta", self.eta)
        check_choice("algo.schedule", self.schedule, ("constant", "robbins_monro"))
        check(0.5 < self.rm_exponent <= 1.0, "algo.rm_exponent", self.rm_exponent,
              "a number in (1/2, 1]")
        check_choice("algo.mu", self.mu, ("uniform", "rho"))


@dataclass
class ActorCriticConfig(AlgoConfig):
    """Algorithms 3, 4 and 6: robust TD critic and geometric-horizon actor."""

    actor_lr: float = MISSING
    critic_lr: float = MISSING
    optimizer: str = MISSING  # sgd | adam
    critic_optimizer: str | None = MISSING  # sgd | adam; None: the same as optimizer
    critic_steps: int = MISSING  # T_c: robust TD updates per iteration
    td_batch: int = MISSING  # transitions per TD update; 1 is the paper's sequential algorithm
    pairs: int = MISSING  # M: trajectory pairs per actor step
    worst_over: str = MISSING  # auto | all | batch | memory: where V* and x_0 are taken
    memory_size: int = MISSING  # capacity of the worst-state memory (worst_over=memory)
    max_horizon: int = MISSING  # cap on the geometric horizon T (a safety net)
    mu: str = MISSING  # optimisation measure s_0 ~ mu of the B trajectories: uniform | rho
    td_restart: float = MISSING  # per-step probability that a TD chain restarts (0: Alg. 3)
    actor_steps: int = MISSING  # optimiser steps per iteration on one sample (Alg. 4: 1)
    value_scale: str = MISSING  # fixed: Q = MLP | auto: Q in the units of the returns
    lr_schedule: str = MISSING  # constant | linear: actor step decays to 0 over the budget
    critic_lr_schedule: str = MISSING  # constant | linear: the critic's step decays likewise
    actor_step: str = MISSING  # gradient: Alg. 4's B + κD | natural | mirror (discrete) | pathwise
    mirror_eta: float = MISSING  # actor_step=mirror: the mirror-descent step η of its target
    mirror_fit: str = MISSING  # actor_step=mirror: cross_entropy | logits | gated
    mirror_mix: float = MISSING  # actor_step=mirror: the target starts from (1-ε)π_t + ε/A
    clip_range: float = MISSING  # actor_step=clipped: PPO's ε (the ratio's trust region)
    vine_horizon: int = MISSING  # H > 0: the clipped step's draws scored by H-step rollouts
    ent_coef: float = MISSING  # actor_step=clipped: PPO's entropy bonus β (0: none)
    td_explore: float = MISSING  # chance a TD chain's action is uniform instead of π's (0: Alg. 3)
    td_replay: int = MISSING  # replay buffer of the last N TD transitions (0: Alg. 3, no replay)

    def check(self) -> None:
        super().check()
        for key in ("actor_lr", "critic_lr", "critic_steps", "td_batch", "pairs",
                    "max_horizon"):
            check_positive(f"algo.{key}", getattr(self, key))
        check(self.memory_size >= 2, "algo.memory_size", self.memory_size, "an integer >= 2")
        check_choice("algo.optimizer", self.optimizer, ("sgd", "adam"))
        check_choice("algo.critic_optimizer", self.critic_optimizer, (None, "sgd", "adam"))
        check_choice("algo.worst_over", self.worst_over, ("auto", "all", "batch", "memory"))
        check_choice("algo.mu", self.mu, ("uniform", "rho"))
        check(is_number(self.td_restart) and 0.0 <= self.td_restart <= 1.0, "algo.td_restart",
              self.td_restart, "a probability in [0, 1]")
        check_choice("algo.actor_step", self.actor_step,
                     ("gradient", "natural", "mirror", "pathwise", "clipped"))
        check_positive("algo.mirror_eta", self.mirror_eta)
        # torch: imported when a config is checked
        from robust_ac.sampler import MIRROR_FITS, check_clipped_options

        check_choice("algo.mirror_fit", self.mirror_fit, MIRROR_FITS)
        check(is_number(self.mirror_mix) and 0.0 <= self.mirror_mix < 1.0, "algo.mirror_mix",
              self.mirror_mix, "a probability in [0, 1)")
        check(is_number(self.clip_range) and 0.0 < self.clip_range < 1.0, "algo.clip_range",
              self.clip_range, "a number in (0, 1)")
        check(isinstance(self.vine_horizon, int) and self.vine_horizon >= 0,
              "algo.vine_horizon", self.vine_horizon, "an integer >= 0")
        check(is_number(self.ent_coef) and self.ent_coef >= 0.0, "algo.ent_coef",
              self.ent_coef, "a number >= 0")
        try:  # the rule lives with the sampler, which runs without a config too
            check_clipped_options(self.clip_range if self.actor_step == "clipped" else 0.0,
                                  self.vine_horizon, self.ent_coef)
        except ValueError as err:
            raise ConfigError(f"invalid config: algo.actor_step={self.actor_step!r}; {err}") \
                from None
        check_positive("algo.actor_steps", self.actor_steps)
        check_choice("algo.value_scale", self.value_scale, ("fixed", "auto"))
        check_choice("algo.lr_schedule", self.lr_schedule, ("constant", "linear"))
        check_choice("algo.critic_lr_schedule", self.critic_lr_schedule, ("constant", "linear"))
        check(is_number(self.td_explore) and 0.0 <= self.td_explore <= 1.0, "algo.td_explore",
              self.td_explore, "a probability in [0, 1]")
        check(isinstance(self.td_replay, int) and self.td_replay >= 0, "algo.td_replay",
              self.td_replay, "an integer >= 0")


@dataclass
class RARLConfig(ActorCriticConfig):
    """RARL (Pinto et al. 2017, as paper §7.4 adapts it): agent and adversary (whose action
    is the next state, taken with probability ``train_R``) alternate vanilla AC steps."""

    agent_steps: int = MISSING  # agent AC iterations per alternation (adversary fixed)
    adversary_steps: int = MISSING  # adversary AC iterations per alternation (agent fixed)
    adversary_actor_lr: float | None = MISSING  # None: actor_lr
    adversary_critic_lr: float | None = MISSING  # None: critic_lr

    def check(self) -> None:
        super().check()
        check_positive("algo.agent_steps", self.agent_steps)
        check_positive("algo.adversary_steps", self.adversary_steps)
        for key in ("adversary_actor_lr", "adversary_critic_lr"):  # null means the agent's
            if getattr(self, key) is not None:
                check_positive(f"algo.{key}", getattr(self, key))


# -------------------------------------------------------------------------------- stop_at
# the metrics ``stop_at`` can name (higher is better), by evaluator: exact (tabular models)
# and Monte Carlo (any env)
STOP_METRICS: dict[bool, tuple[str, ...]] = {
    True: ("robust/worst_case_J", "robust/normalized_score", "robust/nominal_J",
           "robust/greedy_worst_case_J"),
    False: ("robust/worst_case_J", "robust/worst_case_J_low", "robust/worst_case_J_high",
            "eval/greedy_return_mean", "eval/nominal_return_mean")}


def parse_stop_at(text: object, exact: bool | None) -> tuple[str, float]:
    """``stop_at="<metric>:<value>"`` as ``(metric, value)``: the metric by its logged name
    (``eval/greedy_return_mean``) or without its prefix (``greedy_return_mean``), one that
    the run's evaluator logs (``exact``: True exact, False Monte Carlo, None either)."""
    names = STOP_METRICS[exact] if exact is not None else tuple(
        dict.fromkeys(STOP_METRICS[True] + STOP_METRICS[False]))
    by = {True: " (logged with exact evaluation)", False: " (logged with Monte Carlo "
          "evaluation)", None: ""}[exact]
    allowed = f"<metric>:<value>, <metric> one of {', '.join(names)}{by}"
    metric, sep, number = str(text).rpartition(":")
    try:
        value = float(number)
    except ValueError:
        value = math.nan
    if not sep or not metric or not math.isfinite(value):
        fail("stop_at", text, f"{allowed}, <value> a number (e.g. stop_at={names[0]}:0.5)")
    full = [n for n in names if metric in (n, n.split("/", 1)[1])]
    if len(full) != 1:
        other = STOP_METRICS[not exact] if exact is not None else ()
        if any(metric in (n, n.split("/", 1)[1]) for n in other):
            allowed += "; this run's evaluator does not log that one"
        fail("stop_at", text, allowed)
    return full[0], value


@dataclass
class PPOConfig(AlgoConfig):
    """Robust PPO (``algo=robust_ppo``) and PPO (``algo=ppo``): ``robust_ac.algos.ppo``."""

    n_envs: int = MISSING  # copies stepped together (B)
    n_steps: int = MISSING  # steps per copy per rollout (T)
    batch_size: int = MISSING  # minibatch size
    n_epochs: int = MISSING  # passes over each rollout
    learning_rate: float = MISSING
    lr_schedule: str = MISSING  # constant | linear (to 0 over the budget)
    clip_range: float = MISSING
    clip_schedule: str = MISSING  # constant | linear
    gae_lambda: float = MISSING
    ent_coef: float = MISSING
    vf_coef: float = MISSING
    max_grad_norm: float = MISSING
    normalize_advantage: bool = MISSING
    normalize_obs: bool = MISSING
    normalize_reward: bool = MISSING
    log_std_init: float = MISSING  # Box actions: the Gaussian's initial log-std
    d_term: bool = MISSING  # the D term (copies restarted at nature's worst state)
    d_share: float = MISSING  # share of the copies that estimate the D term
    state_weighting: str = MISSING  # visited (PPO's) | discounted (Theorem 3.2's d_ρ)
    mu: str = MISSING  # rho | uniform: where the B copies (re)start (uniform: tabular envs)
    worst_over: str = MISSING  # auto | all | memory: where m and the worst state are taken
    memory_size: int = MISSING

    def check(self) -> None:
        super().check()
        for key in ("n_envs", "n_steps", "batch_size", "n_epochs", "learning_rate",
                    "clip_range", "vf_coef", "max_grad_norm"):
            check_positive(f"algo.{key}", getattr(self, key))
        check(self.memory_size >= 2, "algo.memory_size", self.memory_size, "an integer >= 2")
        check(is_number(self.gae_lambda) and 0.0 <= self.gae_lambda <= 1.0, "algo.gae_lambda",
              self.gae_lambda, "a number in [0, 1]")
        check(is_number(self.ent_coef) and self.ent_coef >= 0.0, "algo.ent_coef",
              self.ent_coef, "a number >= 0")
        check(is_number(self.d_share) and 0.0 < self.d_share < 1.0, "algo.d_share",
              self.d_share, "a number in (0, 1)")
        check(is_number(self.log_std_init), "algo.log_std_init", self.log_std_init, "a number")
        for key in ("lr_schedule", "clip_schedule"):
            check_choice(f"algo.{key}", getattr(self, key), ("constant", "linear"))
        check_choice("algo.state_weighting", self.state_weighting, ("visited", "discounted"))
        check_choice("algo.mu", self.mu, ("rho", "uniform"))
        check_choice("algo.worst_over", self.worst_over, ("auto", "all", "memory"))


@dataclass
class SACConfig(AlgoConfig):
    """Robust SAC (``algo=robust_sac``) and SAC (``algo=sac``): ``robust_ac.algos.sac``
    (Box actions only)."""

    n_envs: int = MISSING  # copies stepped together (B)
    n_steps: int = MISSING  # collector steps per iteration (each: B transitions)
    buffer_size: int = MISSING  # replay buffer capacity (transitions)
    learning_starts: int = MISSING  # transitions of uniform actions before the first update
    batch_size: int = MISSING  # transitions per gradient step
    gradient_steps: float = MISSING  # gradient steps per env transition (update-to-data ratio)
    learning_rate: float = MISSING  # Adam's step for the actor, the critics and α
    tau: float = MISSING  # Polyak step of the target critics
    ent_coef_init: float = MISSING  # α at the start (tuned towards entropy -dim(A))
    worst_over: str = MISSING  # auto | all | memory: where m is taken
    memory_size: int = MISSING  # capacity of the worst-state memory
    worst_every: int = MISSING  # gradient steps between re-computations of m
    value_samples: int = MISSING  # draws of π per state in V̄(s) = E_a[min Q̄ - α log π]

    def check(self) -> None:
        super().check()
        for key in ("n_envs", "n_steps", "buffer_size", "batch_size", "gradient_steps",
                    "learning_rate", "ent_coef_init", "worst_every", "value_samples"):
            check_positive(f"algo.{key}", getattr(self, key))
        check(isinstance(self.learning_starts, int) and self.learning_starts >= 0,
              "algo.learning_starts", self.learning_starts, "an integer >= 0")
        check(is_number(self.tau) and 0.0 < self.tau <= 1.0, "algo.tau", self.tau,
              "a number in (0, 1]")
        check(self.memory_size >= 2, "algo.memory_size", self.memory_size, "an integer >= 2")
        check_choice("algo.worst_over", self.worst_over, ("auto", "all", "memory"))


# -------------------------------------------------------------------------------- top level
@dataclass
class EvalConfig:
    """How runs are scored: exactly (tabular envs) or by Monte Carlo (any env)."""

    method: str = MISSING  # auto (exact where a tabular model exists) | exact | mc
    episodes: int = MISSING  # nominal episodes for the undiscounted return
    rollouts: int = MISSING  # mc: rollouts per start state for a(s), b(s)
    starts: int = MISSING  # mc: start states drawn from rho
    candidates: int = MISSING  # mc: sampled candidate states besides the worst-state memory
    max_steps: int = MISSING  # mc: cap on nominal episodes and discounted rollouts
    tail: float = MISSING  # mc: discounted rollouts stop once (γ(1-R))^t <= tail
    level: float = MISSING  # confidence level of the interval
    every: int | None = MISSING  # iterations between evaluations; None: log_every (exact), 10x (mc)

    def check(self) -> None:
        check_choice("eval.method", self.method, ("auto", "exact", "mc"))
        for key in ("episodes", "rollouts", "starts", "candidates", "max_steps"):
            check_positive(f"eval.{key}", getattr(self, key))
        check(is_number(self.level) and 0.0 < self.level < 1.0, "eval.level", self.level,
              "a number in (0, 1)")
        check(is_number(self.tail) and 0.0 <= self.tail < 1.0, "eval.tail", self.tail,
              "a number in [0, 1) (0: run to max_steps)")
        check(self.every is None or (isinstance(self.every, int) and self.every > 0),
              "eval.every", self.every, "a positive integer (or null: every log step where "
              "scoring is exact, every 10th log step with Monte Carlo)")


@dataclass
class Config:
    """The top-level config (``configs/config.yaml``)."""

    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    model: ModelConfig = MISSING
    eval: EvalConfig = MISSING
    seed: int = MISSING
    R: float = MISSING  # uncertainty radius the policy is evaluated at
    sigma: float = MISSING  # soft-min temperature of the smoothed methods (inf: hard min)
    gamma: float = MISSING  # discount (defaults to the env's ``env.gamma``)
    iterations: int | None = MISSING  # None: the algorithm's default budget
    log_every: int = MISSING
    checkpoint_every: int = MISSING  # 0: only at the end (and on SIGINT/SIGTERM)
    threads: int = MISSING
    device: str = MISSING
    resume: str | None = MISSING  # a run directory to continue
    progress: bool = MISSING
    save_policies: bool = MISSING  # policies.npz: the policy at every log step (Alg. 5 plots)
    stop_at: str | None = MISSING  # "<metric>:<value>": stop once an evaluation reaches it

    def check(self) -> None:
        check_seed("seed", self.seed)
        check_unit("R", self.R)
        check_unit("gamma", self.gamma)
        check_sigma("sigma", self.sigma)
        check(self.iterations is None or self.iterations > 0, "iterations", self.iterations,
              "a positive integer (or null: the algorithm's default)")
        check_positive("log_every", self.log_every)
        every = self.eval.every
        check(every is None or every % self.log_every == 0, "eval.every", every,
              f"a multiple of log_every={self.log_every} (evaluations happen at log steps)")
        check(self.checkpoint_every >= 0, "checkpoint_every", self.checkpoint_every,
              "an integer >= 0 (0: only at the end)")
        check_positive("threads", self.threads)
        check(self.device == "cpu" or str(self.device).startswith("cuda"), "device",
              self.device, "cpu or cuda[:N]")
        if self.stop_at is not None:
            method, kind = self.eval.method, self.env.kind
            exact = {"exact": True, "mc": False}.get(
                method, True if kind in ("garnet", "npz", "toy_text") else
                False if kind == "classic" else None)  # env=gym: known once it is built
            parse_stop_at(self.stop_at, exact)
