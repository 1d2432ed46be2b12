"""A trained policy outside the trainer: ``policy.pt`` in a run dir, ``load_policy(run_dir)``.

``load_policy`` returns an object with Stable-Baselines3's ``predict(obs, deterministic=True)
-> (action, None)`` for one observation or a batch, taking the observations of gymnasium's
own env (a state index for toy-text envs, the observation vector for classic control)::

    import gymnasium as gym
    from robust_ac import load_policy
    policy = load_policy("outputs/2026-12-13/12-00-00_robust_ac_CartPole-v1_R0.05_s0")
    env = gym.make("CartPole-v1"); obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)

A ``policy.pt`` that cannot be read back (empty, truncated, not written by ``torch.save``, or
not a saved policy) raises ``PolicyError``, a ``ConfigError`` whose one-line message names
the file and the reason (``checkpoint.why_unreadable``) and says what to do.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from robust_ac.checkpoint import why_unreadable
from robust_ac.errors import ConfigError
from robust_ac.policies import GaussianPolicy, Policy, make_policy
from robust_ac.run_dir import POLICY

POLICY_FILE = POLICY  # the run dir's policy file (robust_ac.run_dir)
PAYLOAD_KEYS = ("spec", "state_dict", "env_id", "features")  # what save_policy writes
FIX = "retrain the run, or point at another run dir"


class PolicyError(ConfigError):
    """A ``policy.pt`` that cannot be loaded; the message names the file, the reason and
    what to do."""


def save_policy(path: str | Path, policy: Policy, env_id: str,
                features: Tensor | None = None) -> None:
    """Write ``policy`` (its class, sizes and weights), the gymnasium id it was trained on and,
    for a tabular env observed through features, the state -> features table."""
    payload = {"spec": dict(policy.spec), "state_dict": policy.state_dict(), "env_id": env_id,
               "features": None if features is None else features.detach().cpu()}
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


class LoadedPolicy:
    """A saved policy over gymnasium observations (SB3's ``predict`` interface)."""

    def __init__(self, policy: Policy, env_id: str, features: Tensor | None) -> None:
        self.policy, self.env_id, self.features = policy.eval(), env_id, features

    def _obs(self, obs: Any) -> tuple[Tensor, bool]:
        x = torch.as_tensor(np.asarray(obs))
        if self.policy.index_input or self.features is not None:  # state indices
            single = x.ndim == 0
            idx = x.reshape(-1).long()
            return (idx if self.features is None else self.features[idx]), single
        width = self.policy.spec["n_inputs"]
        single = x.ndim == 1
        return x.reshape(-1, width).to(torch.float64), single

    def action_probs(self, obs: Any) -> np.ndarray:
        """``π(.|o)`` for one observation (A,) or a batch (B, A)."""
        x, single = self._obs(obs)
        with torch.no_grad():
            probs = self.policy.probs(x).numpy()
        return probs[0] if single else probs

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, None]:
        """The action for ``obs`` (the most likely one, or the clipped mean of a Gaussian
        policy, when ``deterministic``; else a draw seeded from numpy's global generator),
        as SB3's ``predict``: ``(action, None)``."""
        if self.policy.continuous:
            return self._predict_continuous(obs, deterministic), None
        probs = np.atleast_2d(self.action_probs(obs))
        if deterministic:
            actions = probs.argmax(-1)
        else:
            cum = probs.cumsum(-1)
            actions = (np.random.random((probs.shape[0], 1)) > cum).sum(-1)
            actions = np.minimum(actions, probs.shape[1] - 1)
        x = np.asarray(obs)
        single = x.ndim == (0 if (self.policy.index_input or self.features is not None) else 1)
        return (actions[0] if single else actions), None


    def _predict_continuous(self, obs: Any, deterministic: bool) -> np.ndarray:
        policy = self.policy
        assert isinstance(policy, GaussianPolicy)
        x, single = self._obs(obs)
        with torch.no_grad():
            if deterministic:
                actions = policy.clip(policy.mean(x))
            else:
                gen = torch.Generator().manual_seed(int(np.random.randint(2**31)))
                actions = policy.clip(policy.sample_raw(x, gen)[0])
        out = actions.numpy().astype(np.float32)
        return out[0] if single else out


def load_policy(run_dir: str | Path) -> LoadedPolicy:
    """The policy a run saved (``<run_dir>/policy.pt``); raises ``FileNotFoundError`` when
    there is none and ``PolicyError`` when it cannot be loaded."""
    path = Path(run_dir) / POLICY_FILE
    if not path.exists():
        raise FileNotFoundError(f"{run_dir} holds no saved policy ({POLICY_FILE}): is it a "
                                "finished run directory?")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # pickle, zip and torch errors of every kind
        raise PolicyError(f"policy {path} is unreadable ({why_unreadable(path, err)}); "
                          f"{FIX}") from err
    if not isinstance(payload, dict):
        raise PolicyError(f"policy {path} is unreadable (it holds a "
                          f"{type(payload).__name__}, not a saved policy); {FIX}")
    missing = [k for k in PAYLOAD_KEYS if k not in payload]
    if missing:
        raise PolicyError(f"policy {path} is unreadable (not a saved policy: no "
                          f"{', '.join(missing)}); {FIX}")
    try:
        return _policy_of(payload)
    except Exception as err:  # a spec or weights that do not fit each other
        detail = " ".join(str(err).split())[:200]
        raise PolicyError(f"policy {path} is unreadable (its spec and weights do not fit: "
                          f"{type(err).__name__}: {detail}); {FIX}") from err


def _policy_of(payload: dict[str, Any]) -> LoadedPolicy:
    """The policy ``save_policy`` wrote into ``payload``."""
    spec = payload["spec"]
    box = spec.get("box")
    policy = make_policy("mlp" if spec["kind"] == "gaussian" else spec["kind"],
                         spec["n_inputs"], spec["n_actions"], tuple(spec["hidden"]),
                         spec["activation"], getattr(torch, spec.get("dtype", "float64")),
                         index_input=spec["index_input"],
                         box=None if box is None else (box[0], box[1]),
                         gaussian_mean=spec.get("mean", "linear"))  # older runs: linear
    if "obs_norm_clip" in spec:  # trained on normalised observations (robust_ppo)
        policy.normalize_observations(spec["obs_norm_clip"])
    policy.load_state_dict(payload["state_dict"])
    return LoadedPolicy(policy, payload["env_id"], payload["features"])
