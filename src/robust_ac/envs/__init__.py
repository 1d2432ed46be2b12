"""Environments: Garnet, gymnasium toy-text models, their gymnasium envs, the batched simulator."""

from __future__ import annotations

from typing import Any

from robust_ac.envs.garnet import garnet
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.envs.tabular_env import TabularEnv
from robust_ac.envs.toy_text import from_gymnasium
from robust_ac.mdp import TabularMDP

ALIASES = {"taxi": "Taxi-v4", "frozenlake": "FrozenLake-v1", "cliffwalking": "CliffWalking-v1"}


def make_tabular(name: str, gamma: float = 0.9, **kwargs: Any) -> TabularMDP:
    """The ``TabularMDP`` called ``name``: ``"garnet"`` (kwargs of ``garnet``) or a gymnasium
    toy-text id such as ``"Taxi-v4"`` (kwargs go to ``gymnasium.make``); ``"taxi"``,
    ``"frozenlake"`` and ``"cliffwalking"`` are short names. The default discount 0.9 is ours:
    the paper does not state its discount.
    """
    if name == "garnet":
        return garnet(gamma=gamma, **kwargs)
    return from_gymnasium(ALIASES.get(name.lower(), name), gamma=gamma, **kwargs)


def make_env(name: str, gamma: float = 0.9, max_episode_steps: int | None = None,
             **kwargs: Any) -> TabularEnv:
    """A ``gymnasium.Env`` sampling from ``make_tabular(name, gamma, **kwargs)``."""
    return TabularEnv(make_tabular(name, gamma, **kwargs), max_episode_steps=max_episode_steps)


__all__ = ["ALIASES", "BatchedSimulator", "TabularEnv", "from_gymnasium", "garnet",
           "make_env", "make_tabular"]
