"""Typed config schemas (registered in Hydra's ConfigStore) and their validation.

Each YAML file under ``configs/`` extends one of these dataclasses, so a mistyped key or a
wrongly typed value fails when the config is composed. ``validate`` checks ranges before any
work starts and raises ``ConfigError`` naming the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


class ConfigError(ValueError):
    """An invalid configuration value; the message names the key and the allowed range."""


@dataclass
class EnvConfig:
    """A tabular environment: ``name`` is ``garnet`` or a gymnasium toy-text id."""

    name: str = MISSING
    # Garnet only (ignored by toy-text envs)
    n_states: int = 12
    n_actions: int = 6
    branching: int | None = None
    reward: str = "paper"
    seed: int = 0
    # gymnasium toy-text only: keyword arguments of gymnasium.make
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass
class ModelConfig:
    """Policy and critic classes; ``None`` lets the algorithm pick its own default class."""

    policy: str | None = None  # direct | softmax | mlp
    policy_hidden: list[int] = field(default_factory=lambda: [15])
    critic: str | None = None  # tabular | mlp
    critic_hidden: list[int] = field(default_factory=lambda: [20])
    activation: str = "tanh"


@dataclass
class AlgoConfig:
    """Fields every algorithm has. ``train_R``/``train_sigma`` say what it trains against;
    the run's top-level ``R`` is always the radius it is *evaluated* at."""

    name: str = MISSING
    train_R: float = MISSING
    train_sigma: float = math.inf
    iterations: int = 1000  # the default budget when the top-level ``iterations`` is null


@dataclass
class RPGConfig(AlgoConfig):
    """Algorithms 1 and 2: exact (smoothed) robust policy (sub)gradient ascent."""

    lr: float = 0.1
    schedule: str = "constant"  # constant | robbins_monro
    kappa: float = 0.75  # robbins_monro: lr_t = lr / (t + 1) ** kappa, kappa in (1/2, 1]
    mu: str = "uniform"  # optimisation measure: uniform | rho


@dataclass
class ActorCriticConfig(AlgoConfig):
    """Algorithms 3, 4 and 6: robust TD critic and geometric-horizon actor."""

    actor_lr: float = 0.05
    critic_lr: float = 0.05
    optimizer: str = "sgd"  # sgd | adam
    critic_optimizer: str | None = None  # sgd | adam; None: the same as optimizer
    critic_steps: int = 30  # T_c: robust TD updates per iteration
    td_batch: int = 256  # transitions per TD update; 1 is the paper's sequential algorithm
    pairs: int = 64  # M: trajectory pairs per actor step
    worst_over: str = "all"  # V* over "all" states, or over the states in the "batch"
    max_horizon: int = 10_000  # cap on the geometric horizon T (a safety net)
    mu: str = "uniform"  # optimisation measure s_0 ~ mu of the B trajectories: uniform | rho
    td_restart: float = 0.0  # per-step probability that a TD chain restarts from mu (0: Alg. 3)


@dataclass
class RARLConfig(ActorCriticConfig):
    """RARL (Pinto et al. 2017, as paper §7.4 adapts it): agent and adversary (whose action
    is the next state, taken with probability ``train_R``) alternate vanilla AC steps."""

    agent_steps: int = 1  # agent AC iterations per alternation (adversary fixed)
    adversary_steps: int = 1  # adversary AC iterations per alternation (agent fixed)
    adversary_actor_lr: float | None = None  # None: actor_lr
    adversary_critic_lr: float | None = None  # None: critic_lr


@dataclass
class Config:
    """The top-level config (``configs/config.yaml``)."""

    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    model: ModelConfig = field(default_factory=ModelConfig)
    seed: int = 0
    R: float = 0.15  # uncertainty radius the policy is evaluated at
    sigma: float = math.inf  # soft-min temperature of the smoothed methods (inf: hard min)
    gamma: float = 0.9  # the paper does not state its discount: 0.9 is ours
    iterations: int | None = None  # None: the algorithm's default budget
    log_every: int = 10
    checkpoint_every: int = 0  # 0: only at the end (and on SIGINT/SIGTERM)
    threads: int = 1  # torch CPU threads: 1 is fastest for small tabular solves
    device: str = "cpu"
    resume: str | None = None  # a run directory to continue
    progress: bool = True
    save_policies: bool = False  # policies.npz: the policy at every log step (Alg. 5 plots)


def register_configs() -> None:
    """Register the schemas under ``schema`` names that the YAML files extend."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(group="env", name="env_schema", node=EnvConfig)
    cs.store(group="algo", name="rpg_schema", node=RPGConfig)
    cs.store(group="algo", name="actor_critic_schema", node=ActorCriticConfig)
    cs.store(group="algo", name="rarl_schema", node=RARLConfig)
    cs.store(group="model", name="model_schema", node=ModelConfig)


def _fail(key: str, value: object, allowed: str) -> None:
    raise ConfigError(f"invalid config: {key}={value!r}; allowed: {allowed}")


def _check(ok: bool, key: str, value: object, allowed: str) -> None:
    if not ok:
        _fail(key, value, allowed)


def validate(cfg: Any) -> None:  # noqa: C901  (a flat list of checks)
    """Check every value's range; raise ``ConfigError`` naming the first bad key."""
    from robust_ac.algos import ALGORITHMS  # the registry, imported late (it imports us)

    def unit(key: str, v: float) -> None:
        _check(isinstance(v, int | float) and 0.0 <= v < 1.0, key, v, "a number in [0, 1)")

    def sig(key: str, v: float) -> None:
        _check(isinstance(v, int | float) and (v > 0 or math.isinf(v)) and not math.isnan(v),
               key, v, "a number > 0, or inf (the hard min)")

    def pos(key: str, v: object) -> None:
        _check(isinstance(v, int | float) and not isinstance(v, bool) and v > 0
               and math.isfinite(v), key, v, "a positive number")

    def seed(key: str, v: object) -> None:
        _check(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32, key, v,
               "an integer in [0, 2**32)")

    seed("seed", cfg.seed)
    unit("R", cfg.R)
    unit("gamma", cfg.gamma)
    sig("sigma", cfg.sigma)
    _check(cfg.iterations is None or cfg.iterations > 0, "iterations", cfg.iterations,
           "a positive integer (or null: the algorithm's default)")
    pos("log_every", cfg.log_every)
    _check(cfg.checkpoint_every >= 0, "checkpoint_every", cfg.checkpoint_every,
           "an integer >= 0 (0: only at the end)")
    pos("threads", cfg.threads)
    _check(cfg.device == "cpu" or str(cfg.device).startswith("cuda"), "device", cfg.device,
           "cpu or cuda[:N]")
    _check(cfg.algo.name in ALGORITHMS, "algo.name", cfg.algo.name,
           f"one of {sorted(ALGORITHMS)}")
    unit("algo.train_R", cfg.algo.train_R)
    sig("algo.train_sigma", cfg.algo.train_sigma)
    pos("algo.iterations", cfg.algo.iterations)
    for key in ("lr", "actor_lr", "critic_lr", "critic_steps", "td_batch", "pairs",
                "max_horizon", "agent_steps", "adversary_steps"):
        if key in cfg.algo:
            pos(f"algo.{key}", cfg.algo[key])
    for key in ("adversary_actor_lr", "adversary_critic_lr"):  # rarl: null means the agent's
        if cfg.algo.get(key) is not None:
            pos(f"algo.{key}", cfg.algo[key])
    if "schedule" in cfg.algo:
        _check(cfg.algo.schedule in ("constant", "robbins_monro"), "algo.schedule",
               cfg.algo.schedule, "constant or robbins_monro")
        _check(0.5 < cfg.algo.kappa <= 1.0, "algo.kappa", cfg.algo.kappa, "a number in (1/2, 1]")
        _check(cfg.algo.mu in ("uniform", "rho"), "algo.mu", cfg.algo.mu, "uniform or rho")
    if "optimizer" in cfg.algo:
        _check(cfg.algo.optimizer in ("sgd", "adam"), "algo.optimizer", cfg.algo.optimizer,
               "sgd or adam")
        _check(cfg.algo.worst_over in ("all", "batch"), "algo.worst_over", cfg.algo.worst_over,
               "all or batch")
        _check(cfg.algo.get("critic_optimizer") in (None, "sgd", "adam"),
               "algo.critic_optimizer", cfg.algo.get("critic_optimizer"), "null, sgd or adam")
        _check(0.0 <= cfg.algo.get("td_restart", 0.0) <= 1.0, "algo.td_restart",
               cfg.algo.get("td_restart"), "a probability in [0, 1]")
        _check(cfg.algo.get("mu", "uniform") in ("uniform", "rho"), "algo.mu",
               cfg.algo.get("mu"), "uniform or rho")
    _check(cfg.model.policy in (None, "direct", "softmax", "mlp"), "model.policy",
           cfg.model.policy, "null, direct, softmax or mlp")
    _check(cfg.model.critic in (None, "tabular", "mlp"), "model.critic", cfg.model.critic,
           "null, tabular or mlp")
    for key in ("policy_hidden", "critic_hidden"):
        sizes = list(cfg.model[key])
        _check(all(isinstance(h, int) and h > 0 for h in sizes), f"model.{key}", sizes,
               "a list of positive layer sizes")
    _check(cfg.model.activation in ("tanh", "relu", "elu", "sigmoid"), "model.activation",
           cfg.model.activation, "tanh, relu, elu or sigmoid")
    if cfg.env.name == "garnet":
        seed("env.seed", cfg.env.seed)
        pos("env.n_states", cfg.env.n_states)
        pos("env.n_actions", cfg.env.n_actions)
        _check(cfg.env.branching is None or 1 <= cfg.env.branching <= cfg.env.n_states,
               "env.branching", cfg.env.branching, f"null (dense) or 1..{cfg.env.n_states}")
        _check(cfg.env.reward in ("paper", "random"), "env.reward", cfg.env.reward,
               "paper or random")
        _check(cfg.env.reward != "paper" or cfg.env.n_actions >= 2, "env.n_actions",
               cfg.env.n_actions, "at least 2 with env.reward=paper")
    else:
        import gymnasium as gym

        from robust_ac.envs import ALIASES

        env_id = ALIASES.get(cfg.env.name.lower(), cfg.env.name)
        _check(env_id in gym.registry, "env.name", cfg.env.name,
               "garnet, taxi, frozenlake, cliffwalking, or a registered gymnasium toy-text id")
