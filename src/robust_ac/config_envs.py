"""The env schemas (``env.kind``: garnet | toy_text | classic | gym | npz | mujoco), the keys
that moved out of the env files, and the ``npz_gamma`` resolver (registered on import).
``robust_ac.config`` re-exports every name here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING, OmegaConf

from robust_ac.config_checks import (
    ENV_FAMILIES,
    check,
    check_choice,
    check_positive,
    check_seed,
    check_unit,
)


# ----------------------------------------------------------------------------- environments
@dataclass
class EnvConfig:
    """Fields every env has: what the env is. ``kind`` picks the schema: garnet | toy_text |
    classic | gym | npz. The learners' values live with the algorithm and model files, per
    ``family`` (their ``families`` tables)."""

    kind: str = MISSING
    family: str = MISSING  # tabular | discrete | box: which per-family values apply
    name: str = MISSING
    gamma: float = MISSING  # the env's discount (the top-level ``gamma`` defaults to it)

    def check(self) -> None:
        check_unit("env.gamma", self.gamma)
        check_choice("env.family", self.family, ENV_FAMILIES)


# keys that left the env files for the algorithm and model files: ``env.<key>=...`` on the
# command line (or in a saved run config) is told its new name
MOVED_KEYS: dict[str, str] = {
    **{f"env.{key}": f"algo.{key}" for key in (
        "actor_lr", "critic_lr", "pairs", "critic_steps", "td_restart", "value_scale",
        "lr_schedule", "critic_lr_schedule", "actor_step", "actor_steps", "td_explore",
        "td_replay", "vine_horizon", "ent_coef")},
    "env.ac_iterations": "algo.iterations",
    "env.policy_hidden": "model.policy_hidden", "env.critic_hidden": "model.critic_hidden",
    "env.policy_head_scale": "model.policy_head_scale", "env.net_dtype": "model.dtype"}


def moved(key: str) -> str | None:
    """The one-line refusal of a key that moved out of the env files, or ``None``."""
    new = MOVED_KEYS.get(key)
    if new is None:
        return None
    group, _, name = new.partition(".")
    return (f"invalid config: {key} is no longer an env key (env files say only what the env "
            f"is); allowed: {new}=... (the defaults per env family: {group}.families.<family>."
            f"{name} in configs/{group}/)")


@dataclass
class GarnetConfig(EnvConfig):
    """Garnet G(n_states, n_actions) (paper §7)."""

    n_states: int = MISSING
    n_actions: int = MISSING
    branching: int | None = MISSING
    reward: str = MISSING
    seed: int = MISSING
    terminal_prob: float = MISSING  # per-pair draw: each (s, a) ends the episode w.p. this

    def check(self) -> None:
        super().check()
        check(self.name == "garnet", "env.name", self.name,
              "garnet with env=garnet; any gymnasium id with env=gym env.name=<id>")
        check_seed("env.seed", self.seed)
        check_unit("env.terminal_prob", self.terminal_prob)
        check_positive("env.n_states", self.n_states)
        check_positive("env.n_actions", self.n_actions)
        check(self.branching is None or 1 <= self.branching <= self.n_states, "env.branching",
              self.branching, f"null (dense) or 1..{self.n_states}")
        check_choice("env.reward", self.reward, ("paper", "random"))
        check(self.reward != "paper" or self.n_actions >= 2, "env.n_actions", self.n_actions,
              "at least 2 with env.reward=paper")


@dataclass
class ToyTextConfig(EnvConfig):
    """A gymnasium env with a tabular model (``unwrapped.P``): Taxi, FrozenLake, ..."""

    kwargs: dict[str, Any] = field(default_factory=dict)  # keyword arguments of gymnasium.make
    observation: str = MISSING  # index (one-hot in the networks) | features (the env's own)

    def check(self) -> None:
        super().check()
        check_choice("env.observation", self.observation, ("index", "features"))


@dataclass
class ClassicConfig(EnvConfig):
    """A classic-control env, batched in torch (CartPole, Acrobot, MountainCar, Pendulum)."""

    max_episode_steps: int | None = MISSING  # null: gymnasium's time limit
    params: dict[str, float] = field(default_factory=dict)  # physical parameters (nominal: {})

    def check(self) -> None:
        super().check()
        check(self.max_episode_steps is None or self.max_episode_steps > 0,
              "env.max_episode_steps", self.max_episode_steps, "a positive integer or null")


@dataclass
class GymConfig(EnvConfig):
    """Any registered gymnasium id (``module:EnvId`` included): a tabular model where the env
    has one (``unwrapped.P``), else a batch of single envs restored through ``state``."""

    kwargs: dict[str, Any] = field(default_factory=dict)
    observation: str = MISSING  # tabular envs: index | features


@dataclass
class NpzConfig(EnvConfig):
    """A tabular model from an ``.npz`` file (``robust_ac.envs.npz``; a run's ``mdp.npz``).

    ``gamma`` defaults to the file's own (the ``npz_gamma`` resolver in ``configs/env/npz.yaml``)
    and the top-level ``gamma`` to ``env.gamma``: ``gamma=...`` on the command line wins.
    """

    path: str = MISSING

    def check(self) -> None:
        super().check()
        check(self.name == "npz", "env.name", self.name, "npz with env=npz")
        check(isinstance(self.path, str) and self.path.strip() != "", "env.path", self.path,
              "the path of an .npz file (e.g. a run's mdp.npz)")


@dataclass
class MujocoConfig(EnvConfig):
    """A gymnasium v5 MuJoCo env batched on ``mujoco.batch`` (Hopper, Walker2d, HalfCheetah,
    InvertedPendulum: ``robust_ac.envs.mujoco_batch``)."""

    max_episode_steps: int | None = MISSING  # null: gymnasium's time limit (1000)
    kwargs: dict[str, Any] = field(default_factory=dict)  # gymnasium's keyword arguments
    params: dict[str, float] = field(default_factory=dict)  # physical parameters (nominal: {})
    randomize: Any = None  # null | {name: [low, high]} | a configs/perturb grid's box
    threads: int | None = None  # the batch's simulation threads (null: the CPUs, at most 8)

    def check(self) -> None:
        super().check()
        check(self.max_episode_steps is None or self.max_episode_steps > 0,
              "env.max_episode_steps", self.max_episode_steps, "a positive integer or null")
        check(self.threads is None or (isinstance(self.threads, int) and self.threads >= 1),
              "env.threads", self.threads, "a positive integer or null (the CPUs, at most 8)")


ENV_SCHEMAS: dict[str, type[EnvConfig]] = {"garnet": GarnetConfig, "toy_text": ToyTextConfig,
                                           "classic": ClassicConfig, "gym": GymConfig,
                                           "npz": NpzConfig, "mujoco": MujocoConfig}


def _npz_gamma(default: float, _parent_: Any) -> float:
    """The ``npz_gamma`` resolver (``env.gamma: ${npz_gamma:0.9}``): the discount stored in
    the ``.npz`` at the sibling ``path``, or ``default`` where the file has none, is not set
    yet or cannot be read (``robust_ac.envs.make`` then reports why, in one line)."""
    from robust_ac.envs.npz import file_gamma

    if OmegaConf.is_missing(_parent_, "path") or not isinstance(_parent_.get("path"), str):
        return float(default)
    found = file_gamma(_parent_.path)
    return float(default) if found is None else found


OmegaConf.register_new_resolver("npz_gamma", _npz_gamma, replace=True)
