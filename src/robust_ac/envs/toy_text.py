"""Tabular models of gymnasium's toy-text environments (Taxi, FrozenLake, CliffWalking)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from robust_ac.mdp import TabularMDP


def from_gymnasium(env_id: str, gamma: float = 0.9, **env_kwargs: Any) -> TabularMDP:
    """The exact model of a gymnasium env that exposes ``unwrapped.P`` (e.g. ``"Taxi-v4"``).

    ``P[s][a]`` lists ``(prob, next_state, reward, terminated)``; a terminating outcome moves
    its mass to the terminal outcome (so that row of our ``P`` sums to less than 1), rewards
    are averaged over outcomes, and ``rho`` is the env's ``initial_state_distrib``. Time
    limits are truncation, not termination, and are ignored by the model.
    """
    if env_kwargs.get("fickle_passenger"):
        raise ValueError("fickle_passenger=True changes Taxi inside step(), not in its model P: "
                         "the tabular model would be wrong")
    try:
        env = gym.make(env_id, **env_kwargs)
    except gym.error.Error as err:
        raise ValueError(f"unknown gymnasium env id {env_id!r}: {err}") from err
    raw = env.unwrapped
    model = getattr(raw, "P", None)
    if model is None or not isinstance(env.observation_space, gym.spaces.Discrete):
        raise ValueError(f"{env_id!r} does not expose a tabular model (unwrapped.P)")
    obs_space, act_space = env.observation_space, env.action_space
    assert isinstance(obs_space, gym.spaces.Discrete) and isinstance(act_space, gym.spaces.Discrete)
    n, A = int(obs_space.n), int(act_space.n)
    P = np.zeros((n, A, n))
    r = np.zeros((n, A))
    for s in range(n):
        for a in range(A):
            for prob, s_next, reward, terminated in model[s][a]:
                r[s, a] += prob * reward
                if not terminated:
                    P[s, a, int(s_next)] += prob
    rho = np.asarray(getattr(raw, "initial_state_distrib", np.full(n, 1.0 / n)), dtype=float)
    env.close()
    return TabularMDP(torch.as_tensor(P), torch.as_tensor(r), gamma,
                      torch.as_tensor(rho / rho.sum()))


def state_features(env_id: str, **env_kwargs: Any) -> np.ndarray:
    """The env's own features of each state (n, k), each factor one-hot encoded.

    Envs with ``unwrapped.decode`` (Taxi: taxi row, column, passenger location, destination:
    5 + 5 + 5 + 4 = 19 inputs) are decoded into their factors; grid worlds (``nrow``/``ncol``
    as FrozenLake, or ``shape`` as CliffWalking) into row and column. Raises ``ValueError``
    for an env with neither.
    """
    env = gym.make(env_id, **env_kwargs)
    raw: Any = env.unwrapped
    space: Any = env.observation_space
    n = int(space.n)
    if hasattr(raw, "decode"):
        factors = np.array([list(raw.decode(s)) for s in range(n)], dtype=np.int64)
    elif hasattr(raw, "ncol") or hasattr(raw, "shape"):
        ncol = int(raw.ncol) if hasattr(raw, "ncol") else int(raw.shape[1])
        factors = np.stack([np.arange(n) // ncol, np.arange(n) % ncol], axis=1)
    else:
        env.close()
        raise ValueError(f"{env_id!r} has no state features (no unwrapped.decode, nor a grid "
                         "shape): use env.observation=index")
    env.close()
    sizes = factors.max(axis=0) + 1
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    features = np.zeros((n, int(sizes.sum())))
    features[np.arange(n)[:, None], factors + offsets] = 1.0
    return features
