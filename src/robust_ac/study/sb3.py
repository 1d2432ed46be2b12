"""The stable-baselines3 baselines of the studies: training PPO and SAC with RL Zoo's
settings, loading a saved model, exporting SB3's ``MlpPolicy`` actor as this project's policy,
and scoring a model on gymnasium's own env or over a perturbation grid on the batched port.

stable-baselines3 is an optional extra (``pip install -e '.[bench]'``): it is imported inside
the functions that need it, so this module imports without it (``has_sb3`` says whether it is
there)."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path
from typing import Any

import numpy as np

from robust_ac.study.scoring import GYM_SEED


def has_sb3() -> bool:
    """Whether stable-baselines3 is installed."""
    return importlib.util.find_spec("stable_baselines3") is not None


def export_policy(model: Any) -> Any:
    """SB3's ``MlpPolicy`` actor as this project's policy (``robust_ac.policies``): the same
    tanh MLP and action head, so its greedy action (arg-max logit; a Gaussian's mean, clipped
    to the Box) is SB3's ``predict(obs, deterministic=True)``. A Gaussian's exported log-std
    is 0 (SB3's gSDE noise is state-dependent; only the greedy action is scored here)."""
    import torch
    from torch import nn

    from robust_ac.actions import action_space
    from robust_ac.policies import make_policy

    pol = model.policy
    if pol.activation_fn is not nn.Tanh or getattr(pol, "squash_output", False):
        raise ValueError("only SB3's default MlpPolicy (tanh, no squashing) is exported")
    linears = [m for m in pol.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    linears.append(pol.action_net)
    space = action_space(model.action_space)
    box, n_actions = space.box, space.n
    n_inputs = int(np.prod(model.observation_space.shape))
    ours = make_policy("mlp", n_inputs, n_actions, tuple(m.out_features for m in linears[:-1]),
                       "tanh", torch.float32, index_input=False, box=box)
    net: Any = ours.net
    targets = [m for m in net if isinstance(m, nn.Linear)]
    assert len(targets) == len(linears)
    with torch.no_grad():
        for dst, src in zip(targets, linears, strict=True):
            dst.weight.copy_(src.weight)
            dst.bias.copy_(src.bias)
    return ours


def train_ppo(env_id: str, seed: int, n_envs: int, steps: int,
              hyperparams: dict[str, Any]) -> tuple[Any, float]:
    """SB3 PPO (``MlpPolicy``, CPU, one torch thread) on ``n_envs`` copies of ``env_id``
    with ``hyperparams`` for ``steps`` env steps: the model and the training wall-clock."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    model = PPO("MlpPolicy", make_vec_env(env_id, n_envs=n_envs, seed=seed),
                seed=seed, device="cpu", verbose=0, **hyperparams)
    model.learn(total_timesteps=steps)
    return model, time.perf_counter() - t0


def train_mujoco(env_id: str, algo: str, steps: int, seed: int) -> tuple[Any, Any, float]:
    """PPO or SAC at RL Zoo's MuJoCo settings (PPO: ``normalize: true``; SAC:
    ``learning_starts: 10000``; one env, SB3's defaults otherwise) for ``steps`` env steps:
    the model, its VecNormalize (None for SAC) and the training wall-clock."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = make_vec_env(env_id, n_envs=1, seed=seed)
    norm = None
    if algo == "ppo":
        norm = venv = VecNormalize(venv, gamma=0.99)
        model: Any = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    else:
        model = SAC("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                    learning_starts=10_000)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model, norm, time.perf_counter() - t0


def save_model(model: Any, norm: Any, path: Path) -> None:
    """``model`` at ``path`` (``.zip``) and its VecNormalize beside it (``.vecnormalize.pkl``)."""
    model.save(path.with_suffix(".zip"))
    if norm is not None:
        norm.save(str(path.with_suffix(".vecnormalize.pkl")))


def load_model(path: Path, algo: str, env_id: str) -> tuple[Any, Any]:
    """A model saved by ``save_model`` (``path``: its ``.zip``) and its VecNormalize (PPO),
    frozen."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    model = (PPO if algo == "ppo" else SAC).load(path, device="cpu")
    norm = None
    if algo == "ppo":
        norm = VecNormalize.load(str(path.with_suffix(".vecnormalize.pkl")),
                                 make_vec_env(env_id, n_envs=1))
        norm.training = False
    return model, norm


def grid_env(env_id: str, grid: str) -> tuple[Any, Any]:
    """The batched port of ``env_id`` (its configs/env file) and the ``Grid`` of a
    ``configs/perturb`` grid for it; ``ConfigError`` (one line) where either is missing."""
    import torch
    import yaml
    from omegaconf import OmegaConf

    from robust_ac.envs import make
    from robust_ac.errors import ConfigError
    from robust_ac.evaluation.grids import grid_axes, grid_dir, load_grid
    from robust_ac.evaluation.perturbed import Grid

    spec = load_grid(grid)
    if spec.get("env") != env_id:
        raise ConfigError(f"--grid {grid} is for {spec.get('env')}, not {env_id}")
    files = {p: yaml.safe_load(p.read_text()) for p in (grid_dir().parent / "env").glob("*.yaml")}
    ports = [p for p, c in files.items() if c.get("kind") == "mujoco" and c.get("name") == env_id]
    if len(ports) != 1:
        raise ConfigError(f"{env_id} has no batched port in configs/env to play a grid on")
    env: Any = make(OmegaConf.load(ports[0]), float(files[ports[0]]["gamma"]),
                    torch.Generator()).env
    axes = grid_axes(spec, grid)
    if spec.get("scale"):
        axes = {k: [v * float(env.params[k]) for v in vs] for k, vs in axes.items()}
    return env, Grid.of(**axes)


def grid_score(model: Any, norm: Any, env_id: str, grid: str, episodes: int) -> dict[str, Any]:
    """The greedy policy over a ``configs/perturb`` grid on the batched port of ``env_id``:
    the grid's average and worst point and each point's mean return (``perturb``'s record)."""
    import torch

    from robust_ac.evaluation.perturbed import GridResult, grid_returns

    env, g = grid_env(env_id, grid)

    def act(states: torch.Tensor) -> torch.Tensor:
        obs = env.observe(states).cpu().numpy()
        x = norm.normalize_obs(obs) if norm is not None else obs
        action, _ = model.predict(x, deterministic=True)
        return torch.as_tensor(action, dtype=torch.float64)

    gen = torch.Generator().manual_seed(0)
    returns = grid_returns(env, act, g.points, episodes, env.max_episode_steps, gen)
    res = GridResult(g, {"greedy": returns.numpy()})
    summary = res.summary()
    return {"grid_name": grid, "grid_average": summary["average"],
            "grid_worst": summary["worst"], "axes": {k: list(v) for k, v in g.axes.items()},
            "grid": [float(x) for x in res.mean()]}


def gym_returns(model: Any, norm: Any, env_id: str, episodes: int) -> list[float]:
    """Undiscounted returns of the deterministic action on gymnasium's own env, episode k
    from seed ``GYM_SEED + k`` (the observation normalised by ``norm`` where given)."""
    import gymnasium as gym

    env = gym.make(env_id)
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=GYM_SEED + k)
        total, done = 0.0, False
        while not done:
            x = norm.normalize_obs(obs[None]) if norm is not None else obs[None]
            action, _ = model.predict(x, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action[0])
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns
