"""From a composed config to a run: ``validate(cfg)`` then ``build(cfg) -> Run``.

``validate`` merges the config into its schemas (``robust_ac.config``): the env's by
``env.kind``, the algorithm's by ``algo.name`` (the registry ``robust_ac.algos.ALGORITHMS``),
so a key that does nothing or a value of the wrong type is a ``ConfigError``; then each
schema checks its ranges. ``build`` makes the env (``robust_ac.envs.make``), the algorithm
(the exact methods get the tabular model, the others the env) and the evaluator (exact where
a tabular model exists, Monte Carlo otherwise). Scripts and tests use it as the trainer does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    MissingMandatoryValue,
    OmegaConfBaseException,
)

from robust_ac.actions import is_tabular
from robust_ac.algos import ALGORITHMS, Algorithm
from robust_ac.config import (
    ENV_SCHEMAS,
    AlgoConfig,
    Config,
    ConfigError,
    EvalConfig,
    ModelConfig,
    moved,
)
from robust_ac.envs import ALIASES, BatchedEnv, import_env_module, make
from robust_ac.evaluation import Evaluator
from robust_ac.mdp import TabularMDP


def _fields(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _schema(cfg: Any) -> DictConfig:
    """The typed schema this config must fit (chosen by ``env.kind`` and ``algo.name``)."""
    for key in ("env", "algo"):
        if not isinstance(cfg.get(key), DictConfig):
            raise ConfigError(f"invalid config: {key} is missing; allowed: a config group "
                              f"choice, e.g. {key}=garnet" if key == "env" else
                              f"invalid config: {key} is missing; allowed: algo=<name>")
    kind, name = cfg.env.get("kind"), cfg.algo.get("name")
    if kind not in ENV_SCHEMAS:
        raise ConfigError(f"invalid config: env.kind={kind!r}; allowed: "
                          f"{' | '.join(ENV_SCHEMAS)}")
    if name not in ALGORITHMS:
        raise ConfigError(f"invalid config: algo.name={name!r}; allowed: one of "
                          f"{', '.join(ALGORITHMS)}")
    schema = OmegaConf.structured(Config)
    schema.env = OmegaConf.structured(ENV_SCHEMAS[kind])
    schema.algo = OmegaConf.structured(ALGORITHMS[name].config)
    schema.model = OmegaConf.structured(ModelConfig)
    schema.eval = OmegaConf.structured(EvalConfig)
    return schema


def _unknown(node: Any, cls: type, prefix: str) -> list[str]:
    keys = set(node) if isinstance(node, DictConfig) else set()
    return sorted(f"{prefix}{k}" for k in keys - set(_fields(cls)))


def _check_keys(cfg: DictConfig, name: str) -> None:
    """Every key of ``cfg`` is one of its schemas' (a key that left the env files is told
    its new name)."""
    spec = ALGORITHMS[name]
    unknown = _unknown(cfg.algo, spec.config, "algo.")
    if unknown:
        fits = [n for n, s in ALGORITHMS.items() if not _unknown(cfg.algo, s.config, "")]
        hint = (f"this is the config of {' / '.join(fits)}: choose the algorithm with "
                f"algo=<name>, not algo.name" if fits else
                f"the keys of algo={name}: {', '.join(_fields(spec.config))}")
        verb = "is not a key" if len(unknown) == 1 else "are not keys"
        raise ConfigError(f"invalid config: {', '.join(unknown)} {verb} of "
                          f"algo.name={name!r}; allowed: {hint}")
    for key, cls in (("env", ENV_SCHEMAS[cfg.env.kind]), ("model", ModelConfig),
                     ("eval", EvalConfig), ("", Config)):
        node = cfg if key == "" else cfg.get(key)
        unknown = _unknown(node, cls, f"{key}." if key else "")
        refusal = next((m for m in map(moved, unknown) if m is not None), None)
        if refusal is not None:
            raise ConfigError(refusal)
        if unknown:
            where = f"env={cfg.env.name} ({cfg.env.kind})" if key == "env" else \
                (key or "the top level")
            verb = "is not a key" if len(unknown) == 1 else "are not keys"
            raise ConfigError(f"invalid config: {', '.join(unknown)} {verb} of {where}; "
                              f"allowed: {', '.join(_fields(cls))}"
                              + ("; new keys go only under env.kwargs (toy-text, gym) or "
                                 "env.params (classic control)" if key == "env" else ""))


def validate(cfg: Any) -> DictConfig:
    """``cfg`` merged into its schemas, every range checked; raises ``ConfigError`` (one
    line naming the key, the value and what is allowed) on the first problem."""
    if not isinstance(cfg, DictConfig):
        cfg = OmegaConf.structured(cfg)
    schema = _schema(cfg)
    name = cfg.algo.name
    _check_keys(cfg, name)
    try:
        typed = OmegaConf.merge(schema, cfg)
        obj = OmegaConf.to_object(typed)
    except MissingMandatoryValue as err:
        raise ConfigError(f"invalid config: {err.full_key} is not set; allowed: a value on "
                          f"the command line ({err.full_key}=...)") from err
    except (ConfigKeyError, ConfigAttributeError) as err:
        raise ConfigError(f"invalid config: {err.full_key} is not a key here; allowed: the "
                          "keys of the schema (python train.py --cfg job shows them)") from err
    except OmegaConfBaseException as err:
        message = str(err).splitlines()[0]
        kinds = {"Float": "a number", "Integer": "an integer", "Boolean": "true or false"}
        allowed = next((v for k, v in kinds.items() if f"to {k}" in message), message)
        if "is not a ListConfig" in message:
            allowed = "a list of ints, e.g. [64, 64]"
        elif "to Dict[" in message or "is not a DictConfig" in message:
            allowed = "a mapping, e.g. {key: value}"
        value = getattr(err, "value", None)
        raise ConfigError(f"invalid config: {err.full_key}={value!r}; allowed: {allowed}") \
            from err
    assert isinstance(obj, Config)
    _check_needs(name, obj.env)
    for part in (obj, obj.env, obj.model, obj.eval, obj.algo):
        part.check()
    if obj.env.kind not in ("garnet", "npz"):  # the others are gymnasium ids
        _check_registered(obj.env.name)
    assert isinstance(typed, DictConfig)
    return typed


def _check_needs(name: str, env: Any) -> None:
    """A tabular-only method on classic control is refused before its own range checks
    (whose messages would not say the real reason)."""
    if ALGORITHMS[name].needs == "box" and env.family != "box":
        raise ConfigError(f"invalid config: algo={name} on env={env.name}; allowed: {name} "
                          "needs Box actions (env=pendulum, env=gym_box); use algo=robust_ppo")
    if ALGORITHMS[name].needs == "tabular" and env.kind == "classic":
        raise ConfigError(f"invalid config: algo={name} on env={env.name}; allowed: "
                          f"{name} needs a tabular env with index observations; use "
                          "algo=robust_ppo, algo=robust_ac or algo=ac")


def _check_registered(name: str) -> None:
    """A gymnasium id (or short name) that ``gymnasium.make`` can find."""
    import gymnasium as gym

    env_id = ALIASES.get(name.lower(), name)
    import_env_module(env_id)  # module:EnvId: one line naming the module or the id
    try:
        gym.spec(env_id.rpartition(":")[2])
    except Exception as err:  # gymnasium raises several error types here
        raise ConfigError(f"invalid config: env.name={name!r}; allowed: a registered gymnasium "
                          f"id (module:EnvId imports the module), e.g. taxi, frozenlake, "
                          f"cliffwalking (toy-text) or CartPole-v1 ({type(err).__name__})") \
            from err


@dataclass
class Run:
    """What a run trains and how it is scored."""

    env: BatchedEnv
    mdp: TabularMDP | None  # the tabular model, where one exists (exact evaluation)
    algorithm: Algorithm
    evaluator: Any  # ``RunEvaluator``: algorithm -> metrics
    generator: torch.Generator


class ExactRunEvaluator:
    """Scores an algorithm exactly from its ``tables()`` (tabular models)."""

    exact = True

    def __init__(self, mdp: TabularMDP, R: float, train_R: float, train_sigma: float) -> None:
        self.evaluator = Evaluator(mdp, R, train_R, train_sigma)

    def __call__(self, algorithm: Algorithm) -> dict[str, float]:
        return self.evaluator.tables(algorithm.tables())

    def rng_state(self) -> torch.Tensor | None:
        """The state of the evaluator's random generator (exact scoring draws nothing)."""
        return None

    def set_rng_state(self, state: torch.Tensor | None) -> None:
        """Restore ``rng_state`` (nothing to restore here)."""

    def summary(self, metrics: dict[str, float]) -> dict[str, Any]:
        """The summary.json entries of the last evaluation."""
        return {"worst_case_J": metrics["robust/worst_case_J"],
                "nominal_J": metrics["robust/nominal_J"], "J_star": self.evaluator.J_star,
                "J_uniform": self.evaluator.J_uniform,
                "normalized_score": metrics["robust/normalized_score"],
                "relative_gap": metrics["robust/relative_gap"],
                "greedy_worst_case_J": metrics["robust/greedy_worst_case_J"],
                "greedy_relative_gap": metrics["robust/greedy_relative_gap"]}


# an evaluation simulates at most this many env steps per training env step so far
# (planned, an upper bound: every rollout run to its horizon, every episode to its limit)
EVAL_SHARE = 1.0
# the fewest start states, sampled candidates, memory candidates and nominal episodes
# that a capped evaluation keeps (``MonteCarloRunEvaluator.plan``)
EVAL_FLOOR = {"starts": 8, "candidates": 8, "memory": 8, "episodes": 10}


class MonteCarloRunEvaluator:
    """Scores an algorithm's policy by Monte Carlo (``robust_ac.evaluation.monte_carlo``),
    with the algorithm's worst-state memory (if any) among nature's candidates.

    Its cost is proportional to training (``plan``): where the algorithm counts its env
    steps, an evaluation whose planned env steps (the start, sampled and memory rows times
    ``eval.rollouts`` rollouts of the rollout horizon, plus the stochastic and greedy nominal
    episodes to the env's time limit) exceed ``EVAL_SHARE`` times the steps trained so far
    thins its starts, sampled candidates, memory candidates and episodes by one factor
    (never below ``EVAL_FLOOR``); ``eval.rollouts`` and the horizon stay. A run long enough
    for the whole plan is scored with ``eval.*`` as configured."""

    exact = False

    def __init__(self, env: BatchedEnv, R: float, eval_cfg: Any, seed: int,
                 own_physics: bool = False) -> None:
        from robust_ac.evaluation.monte_carlo import MonteCarloEvaluator

        self.env = env
        # the candidates from the memory are scored at the env's physics (where training
        # randomised it, their rows carry drawn values)
        self.own_physics = own_physics

        self.evaluator = MonteCarloEvaluator(env, R, episodes=eval_cfg.episodes,
                                             rollouts=eval_cfg.rollouts,
                                             starts=eval_cfg.starts,
                                             candidates=eval_cfg.candidates,
                                             max_steps=eval_cfg.max_steps,
                                             level=eval_cfg.level, seed=seed,
                                             tail=eval_cfg.tail)
        self.configured = {"starts": int(eval_cfg.starts),
                           "candidates": int(eval_cfg.candidates),
                           "episodes": int(eval_cfg.episodes)}

    def rng_state(self) -> torch.Tensor:
        """The state of the evaluator's own generator, which every evaluation draws from:
        checkpointed, so a resumed run evaluates as the uninterrupted one."""
        return self.evaluator.generator.get_state()

    def set_rng_state(self, state: torch.Tensor | None) -> None:
        """Restore ``rng_state`` (``None``: a checkpoint written before it was saved)."""
        if state is not None:
            self.evaluator.generator.set_state(state)

    def rollout_horizon(self) -> int:
        """The steps of one discounted rollout: ``max_steps``, or fewer where
        ``(γ(1-R))^t`` falls to ``tail`` first."""
        ev = self.evaluator
        c, cap = float(self.env.gamma) * (1.0 - float(ev.R)), int(ev.max_steps)
        if c <= 0.0:
            return 1
        if ev.tail > 0.0 and c < 1.0:
            return max(1, min(cap, math.ceil(math.log(ev.tail) / math.log(c))))
        return cap

    def plan(self, trained: int | None, memory: int) -> dict[str, int]:
        """The starts, sampled candidates, memory candidates and episodes of an evaluation
        after ``trained`` training env steps (``None``: uncounted, the configured ones)."""
        full = {**self.configured, "memory": memory}
        if trained is None:
            return full
        limit = getattr(self.env, "max_episode_steps", None)
        length = min(int(self.evaluator.max_steps), int(limit or self.evaluator.max_steps))
        row_steps = int(self.evaluator.rollouts) * self.rollout_horizon()

        def cost(p: dict[str, int]) -> int:
            return (p["starts"] + p["candidates"] + p["memory"]) * row_steps + \
                2 * p["episodes"] * length

        budget = EVAL_SHARE * trained if math.isfinite(EVAL_SHARE) else math.inf
        if cost(full) <= budget:
            return full
        factor = budget / cost(full)
        return {k: min(v, max(EVAL_FLOOR[k], round(factor * v))) for k, v in full.items()}

    def __call__(self, algorithm: Algorithm) -> dict[str, float]:
        states = algorithm.worst_states()
        if self.own_physics and states is not None:
            env: Any = self.env
            states = env.with_physics(states, **env.params)
        size = 0 if states is None else int(states.shape[0])
        plan = self.plan(algorithm.env_steps(), size)
        if states is not None and plan["memory"] < size:  # evenly spaced over the memory
            states = states[torch.linspace(0, size - 1, plan["memory"]).round().long()]
        ev = self.evaluator
        ev.starts, ev.candidates, ev.episodes = plan["starts"], plan["candidates"], \
            plan["episodes"]
        try:
            return ev(algorithm.policy, states)
        finally:
            ev.starts, ev.candidates, ev.episodes = (self.configured[k] for k in
                                                    ("starts", "candidates", "episodes"))

    def summary(self, metrics: dict[str, float]) -> dict[str, Any]:
        out: dict[str, Any] = {
            "worst_case_J": metrics["robust/worst_case_J"],
            "worst_case_J_ci": [metrics["robust/worst_case_J_low"],
                                metrics["robust/worst_case_J_high"]],
            "mc_candidates": int(metrics["robust/mc_candidates"]),
            "nominal_return_mean": metrics["eval/nominal_return_mean"],
            "nominal_return_std": metrics["eval/nominal_return_std"],
            "eval_episodes": int(metrics["eval/episodes"])}
        for key in ("greedy_return_mean", "greedy_return_std"):
            if f"eval/{key}" in metrics:
                out[key] = metrics[f"eval/{key}"]
        return out


def algo_config(node: Any) -> AlgoConfig:
    """The algorithm's config node as its schema's dataclass (``PPOConfig``, ...), what the
    learners take: ``OmegaConf.to_object`` of the node that ``validate`` typed (its
    interpolations, ``${R}`` or the ``families`` table's, resolved against the whole
    config); a node not typed yet is merged into its schema first (resolved likewise)."""
    if isinstance(node, AlgoConfig):
        return node
    cls = ALGORITHMS[node.name].config
    if not issubclass(OmegaConf.get_type(node) or dict, cls):
        node = OmegaConf.merge(OmegaConf.structured(cls), OmegaConf.to_container(node,
                                                                                  resolve=True))
    obj = OmegaConf.to_object(node)
    assert isinstance(obj, cls)
    return obj


def build(cfg: Any) -> Run:
    """The env, algorithm and evaluator of a validated config (``validate``)."""
    device = torch.device(cfg.device)
    seed = int(cfg.seed)
    spec = ALGORITHMS[cfg.algo.name]
    if cfg.iterations is not None:  # the top-level budget is the algorithm's (lr schedules)
        cfg.algo.iterations = int(cfg.iterations)
    algo = algo_config(cfg.algo)
    generator = torch.Generator(device).manual_seed(seed)
    built = make(cfg.env, float(cfg.gamma), generator, device)
    env, mdp = built.env, built.mdp
    name = cfg.algo.name
    if spec.needs == "model":
        if mdp is None:
            raise ConfigError(f"invalid config: algo={name} on env={cfg.env.name}; allowed: "
                              f"{name} needs the tabular model (garnet, a toy-text env or a "
                              "gymnasium env with unwrapped.P); use algo=robust_ppo, "
                              "algo=robust_ac or algo=ac")
        algorithm: Algorithm = spec.cls(mdp, algo, cfg.model, seed)  # type: ignore[call-arg]
    else:
        if spec.needs == "tabular" and not is_tabular(env):
            raise ConfigError(f"invalid config: algo={name} on env={cfg.env.name}; allowed: "
                              f"{name} needs a tabular env with index observations; use "
                              "algo=robust_ppo, algo=robust_ac or algo=ac")
        try:
            algorithm = spec.cls(env, algo, cfg.model, seed)  # type: ignore[call-arg]
        except ValueError as err:
            raise ConfigError(f"invalid config: algo={name}, model.policy={cfg.model.policy}, "
                              f"model.critic={cfg.model.critic} on env={cfg.env.name}; {err}") \
                from err
    method = cfg.eval.method
    if method == "exact" and mdp is None:
        raise ConfigError(f"invalid config: eval.method=exact on env={cfg.env.name}; allowed: "
                          "mc (this env has no tabular model) or auto")
    if mdp is not None and method in ("auto", "exact"):
        evaluator: Any = ExactRunEvaluator(mdp, float(cfg.R), float(cfg.algo.train_R),
                                           float(cfg.algo.train_sigma))
    else:
        # domain randomisation: the policy is scored at the nominal physics
        randomized = bool(getattr(env, "randomize", None))
        scored: Any = env.perturbed() if randomized else env  # type: ignore[attr-defined]
        evaluator = MonteCarloRunEvaluator(scored, float(cfg.R), cfg.eval, seed + 7_919,
                                           own_physics=randomized)
    return Run(env, mdp, algorithm, evaluator, generator)
