"""Environments: the batched protocol and its implementations, and ``make`` from a config.

Tabular models (Garnet, gymnasium toy-text envs through ``unwrapped.P``) run on the batched
``BatchedSimulator``; gymnasium's classic-control envs on their torch ports
(``robust_ac.envs.classic``); gymnasium's v5 Hopper, Walker2d, HalfCheetah and
InvertedPendulum on MuJoCo's batched stepping (``robust_ac.envs.mujoco_batch``); any other
gymnasium id whose state can be restored on a batch of single envs
(``robust_ac.envs.gym_adapter``, the slow path). The classic-control and MuJoCo envs share
the base class ``robust_ac.envs.physical.PhysicalEnv`` (physical parameters, the clock).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch

from robust_ac.envs.garnet import garnet
from robust_ac.envs.npz import load_npz
from robust_ac.envs.protocol import BatchedEnv, Enumerable, Transition, TwoPlayerEnv
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.envs.toy_text import from_gymnasium, state_features
from robust_ac.errors import ConfigError
from robust_ac.mdp import TabularMDP

ALIASES = {"taxi": "Taxi-v4", "frozenlake": "FrozenLake-v1", "cliffwalking": "CliffWalking-v1",
           "cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "mountaincar": "MountainCar-v0",
           "pendulum": "Pendulum-v1", "hopper": "Hopper-v5", "halfcheetah": "HalfCheetah-v5",
           "walker2d": "Walker2d-v5", "inverted_pendulum": "InvertedPendulum-v5"}


def import_env_module(name: str) -> None:
    """For ``name`` = ``module:EnvId``: import ``module`` (which registers ``EnvId`` with
    ``gymnasium.register``) and check that ``EnvId`` is registered; a ``ConfigError`` naming
    the module or the id otherwise. A plain id does nothing here."""
    module, _, bare = name.rpartition(":")
    if not module:
        return
    where = f"invalid config: env.name={name!r}: "
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name is not None and (module == err.name or module.startswith(f"{err.name}.")):
            raise ConfigError(
                f"{where}no module named {module!r}; allowed: a module importable from the "
                f"directory you run in (on PYTHONPATH, e.g. PYTHONPATH=$PWD, or pip-installed;"
                f" docs/guides/custom_env.md)") from err
        raise ConfigError(f"{where}importing module {module!r} failed (ModuleNotFoundError: "
                          f"{err}); allowed: a module whose own imports are installed") from err
    except Exception as err:  # the module's own code failed
        detail = " ".join(str(err).split())[:200]
        raise ConfigError(f"{where}importing module {module!r} failed ({type(err).__name__}: "
                          f"{detail}); allowed: a module that imports without error") from err
    try:
        gym.spec(bare)
    except Exception as err:  # gymnasium raises several error types here
        raise ConfigError(f"{where}module {module!r} imports but registers no gymnasium id "
                          f"{bare!r}; allowed: an id the module registers with "
                          f"gymnasium.register(id={bare!r}, ...) (docs/guides/custom_env.md)"
                          ) from err


def make_tabular(name: str, gamma: float = 0.9, **kwargs: Any) -> TabularMDP:
    """The ``TabularMDP`` called ``name``: ``"garnet"`` (kwargs of ``garnet``) or a gymnasium
    toy-text id such as ``"Taxi-v4"`` (kwargs go to ``gymnasium.make``); ``"taxi"``,
    ``"frozenlake"`` and ``"cliffwalking"`` are short names. The default discount 0.9 is ours:
    the paper does not state its discount.
    """
    if name == "garnet":
        return garnet(gamma=gamma, **kwargs)
    return from_gymnasium(ALIASES.get(name.lower(), name), gamma=gamma, **kwargs)


@dataclass
class Built:
    """What ``make`` returns: the batched env and, for a tabular env, its model."""

    env: BatchedEnv
    mdp: TabularMDP | None


def _has_model(env_id: str, kwargs: dict[str, Any]) -> bool:
    try:
        env = gym.make(env_id, **kwargs)
    except Exception as err:  # gymnasium raises many types for a bad id or bad kwargs
        raise ConfigError(f"invalid config: env.name={env_id!r}, env.kwargs={kwargs!r}; "
                          f"allowed: a registered gymnasium id and keyword arguments "
                          f"gymnasium.make accepts ({type(err).__name__}: {err})") from err
    model = getattr(env.unwrapped, "P", None) is not None and isinstance(
        env.observation_space, gym.spaces.Discrete)
    env.close()
    return model


def _tabular(env_cfg: Any, gamma: float, generator: torch.Generator,
             device: torch.device) -> Built:
    kwargs = dict(env_cfg.get("kwargs") or {})
    if env_cfg.kind == "garnet":
        mdp = garnet(n_states=env_cfg.n_states, n_actions=env_cfg.n_actions,
                     branching=env_cfg.branching, reward=env_cfg.reward, seed=env_cfg.seed,
                     gamma=gamma, terminal_prob=env_cfg.terminal_prob)
        if env_cfg.get("observation", "index") != "index":
            raise ConfigError("invalid config: a Garnet has no features; allowed: index")
        return Built(BatchedSimulator(mdp, generator, device), mdp)
    if env_cfg.kind == "npz":  # the run's gamma (env.gamma defaults to the file's)
        mdp = load_npz(env_cfg.path, gamma)
        return Built(BatchedSimulator(mdp, generator, device), mdp)
    env_id = ALIASES.get(env_cfg.name.lower(), env_cfg.name)
    try:
        mdp = from_gymnasium(env_id, gamma=gamma, **kwargs)
        features = (state_features(env_id, **kwargs) if env_cfg.observation == "features"
                    else None)
    except (TypeError, ValueError, KeyError) as err:
        raise ConfigError(f"invalid config: env.name={env_cfg.name!r}, env.kwargs={kwargs!r}; "
                          "allowed: a gymnasium toy-text id with a tabular model (unwrapped.P) "
                          f"and keyword arguments gymnasium.make accepts ({err})") from err
    feats = None if features is None else torch.as_tensor(features)
    return Built(BatchedSimulator(mdp, generator, device, features=feats), mdp)


def grid_box(name: str) -> dict[str, Any]:
    """The box of a ``configs/perturb`` grid: each axis from its lowest to its highest value
    (``params: {a: [start, stop, num]}``, or ``param`` with ``linspace`` / ``values``)."""
    import yaml

    from robust_ac.paths import CONFIG_DIR

    folder = Path(CONFIG_DIR) / "perturb"
    names = sorted(p.stem for p in folder.glob("*.yaml"))
    if name not in names:
        raise ConfigError(f"invalid config: env.randomize={name!r}; allowed: null, "
                          "{name: [low, high], ...} or a configs/perturb grid: "
                          f"{', '.join(names)}")
    data = yaml.safe_load((folder / f"{name}.yaml").read_text()) or {}
    if data.get("scale"):
        raise ConfigError(f"invalid config: env.randomize={name!r} is a grid of factors "
                          "(scale: true); allowed: a grid of absolute values")
    axes = data.get("params") or {data.get("param"): data.get("linspace") or [
        min(data.get("values") or [0]), max(data.get("values") or [0])]}
    return {str(k): [min(v[:2]), max(v[:2])] for k, v in axes.items()}


def randomize_box(spec: Any) -> dict[str, Any]:
    """``env.randomize`` as a box ``{name: [low, high]}``: null (none), a mapping, or the
    name of a ``configs/perturb`` grid (each of its axes from its first to its last value)."""
    from omegaconf import DictConfig, OmegaConf

    if spec is None:
        return {}
    if isinstance(spec, DictConfig):
        spec = OmegaConf.to_container(spec, resolve=True)
    if isinstance(spec, dict):
        return dict(spec)
    if isinstance(spec, str):
        return grid_box(spec)
    raise ConfigError(f"invalid config: env.randomize={spec!r}; allowed: null, "
                      "{name: [low, high], ...} or the name of a configs/perturb grid")


def _mujoco(env_cfg: Any, env_id: str, gamma: float, generator: torch.Generator,
            device: torch.device) -> BatchedEnv:
    """The batched MuJoCo env of an ``env.kind=mujoco`` config."""
    from omegaconf import OmegaConf

    from robust_ac.envs.mujoco_batch import MUJOCO

    if env_id not in MUJOCO:
        raise ConfigError(f"invalid config: env.name={env_cfg.name!r}; allowed with env kind "
                          f"mujoco: {', '.join(sorted(MUJOCO))}")
    box = randomize_box(env_cfg.get("randomize"))
    kwargs = env_cfg.get("kwargs") or {}
    if OmegaConf.is_config(kwargs):
        kwargs = OmegaConf.to_container(kwargs, resolve=True)
    limit = env_cfg.get("max_episode_steps")
    try:
        return MUJOCO[env_id](gamma=gamma, generator=generator, device=device,
                              max_episode_steps=1000 if limit is None else int(limit),
                              randomize=box, threads=env_cfg.get("threads"),
                              kwargs=dict(kwargs), **dict(env_cfg.get("params") or {}))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"invalid config: {' '.join(str(err).split())}") from err


def make(env_cfg: Any, gamma: float, generator: torch.Generator,
         device: torch.device | str = "cpu") -> Built:
    """The batched env of an env config (``configs/env/*.yaml``) at discount ``gamma``."""
    device = torch.device(device)
    kind = env_cfg.kind
    if kind in ("garnet", "toy_text", "npz"):
        return _tabular(env_cfg, gamma, generator, device)
    env_id = ALIASES.get(str(env_cfg.name).lower(), str(env_cfg.name))
    if kind == "classic":
        from robust_ac.envs.classic import CLASSIC

        if env_id not in CLASSIC:
            raise ConfigError(f"invalid config: env.name={env_cfg.name!r}; allowed with "
                              f"env kind classic: {', '.join(sorted(CLASSIC))}")
        limit: dict[str, Any] = {} if env_cfg.max_episode_steps is None else {
            "max_episode_steps": int(env_cfg.max_episode_steps)}  # None: gymnasium's
        try:
            env = CLASSIC[env_id](gamma=gamma, generator=generator, device=device, **limit,
                                  **dict(env_cfg.params))
        except (TypeError, ValueError) as err:
            raise ConfigError(f"invalid config: env.params={dict(env_cfg.params)!r}; {err}") \
                from err
        return Built(env, None)
    if kind == "mujoco":
        return Built(_mujoco(env_cfg, env_id, gamma, generator, device), None)
    if kind == "gym":
        kwargs = dict(env_cfg.kwargs)
        import_env_module(env_id)
        if _has_model(env_id, kwargs):
            return _tabular(env_cfg, gamma, generator, device)
        from robust_ac.envs.gym_adapter import GymBatchedEnv
        from robust_ac.envs.restore import RestoreError

        try:
            return Built(GymBatchedEnv(env_id, gamma=gamma, generator=generator,
                                       device=device, **kwargs), None)
        except RestoreError as err:
            raise ConfigError(f"invalid config: env.name={env_cfg.name!r}; {err}") from err
    raise ConfigError(f"invalid config: env.kind={kind!r}; allowed: garnet | toy_text | "
                      "classic | mujoco | gym | npz")


__all__ = ["ALIASES", "BatchedEnv", "BatchedSimulator", "Built", "Enumerable", "Transition",
           "TwoPlayerEnv", "from_gymnasium", "garnet", "import_env_module", "load_npz", "make",
           "make_tabular", "state_features"]
