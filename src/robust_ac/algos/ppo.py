"""Robust PPO: the paper's robust gradient ``B + κD`` estimated the way PPO estimates its own.

With ``m`` nature's worst value (``robust_ac.uncertainty.soft_min`` over the worst-state
memory, and ⊥ where the env can terminate) the robust TD error is the nominal one at reward
``r + γR m`` and discount ``γ' = γ(1-R)`` (``robust_ac.targets``); robust GAE(λ) sums those
errors with factor ``γ'λ``, and a state-value critic is fitted to the robust λ-returns. The
robust gradient (Theorem 3.2) is the policy gradient at discount γ' from ρ (B) plus κ times
the same from the worst state (D): a share ``d_share`` of the copies restart at the memory's
worst state (σ soft-min: a draw from its weights) at every episode end and, with probability
``1 - γ'`` per step, so that they visit ``d_{s*}``; their samples are weighted so that the
batch's expected gradient is ``B + κD`` (docs/method.md §6). ``train_R = 0`` is PPO.
The update is Schulman et al.'s clipped surrogate with minibatches and epochs, as in SB3 and
CleanRL; observation normalisation and reward scaling follow SB3's ``VecNormalize``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor, nn

from robust_ac.actions import action_space, policy_table
from robust_ac.algos.base import Algorithm
from robust_ac.collector import Collector, Rollout
from robust_ac.config import PPOConfig
from robust_ac.critics import ValueNet
from robust_ac.envs.protocol import BatchedEnv, Enumerable, obs_dim
from robust_ac.losses import clipped_surrogate
from robust_ac.nets import orthogonal_init
from robust_ac.policies import (
    GaussianPolicy,
    MLPPolicy,
    ObservationNormalizer,
    Policy,
    SquashedGaussianPolicy,
    make_policy,
)
from robust_ac.targets import d_term_coefficient, gae, split_discount, td_errors
from robust_ac.uncertainty import min_weights, soft_min
from robust_ac.worst_states import WorstStateMemory


class RewardScaler:
    """SB3's ``VecNormalize`` reward rule: divide by the running standard deviation of the
    per-copy discounted return ``ret = γ ret + r`` (reset at episode ends), clip at ±10."""

    def __init__(self, size: int, gamma: float, device: torch.device) -> None:
        self.gamma = gamma
        self.ret = torch.zeros(size, dtype=torch.float64, device=device)
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def __call__(self, rewards: Tensor, ends: Tensor) -> Tensor:
        """Scaled rewards (T, B), updating the moments step by step as SB3 does."""
        out = torch.empty_like(rewards, dtype=torch.float64)
        for t in range(rewards.shape[0]):
            self.ret = self.ret * self.gamma + rewards[t].to(torch.float64)
            self._update(self.ret)
            out[t] = (rewards[t] / math.sqrt(self.var + 1e-8)).clamp(-10.0, 10.0)
            self.ret = torch.where(ends[t], torch.zeros_like(self.ret), self.ret)
        return out

    def _update(self, x: Tensor) -> None:
        n = float(x.numel())
        mean, var = float(x.mean()), float(x.var(unbiased=False))
        total = self.count + n
        delta = mean - self.mean
        m2 = self.var * self.count + var * n + delta**2 * self.count * n / total
        self.mean += delta * n / total
        self.var, self.count = m2 / total, total

    def state_dict(self) -> dict[str, Any]:
        return {"ret": self.ret.clone(), "moments": [self.mean, self.var, self.count]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.ret = state["ret"].to(self.ret.device)
        self.mean, self.var, self.count = (float(x) for x in state["moments"])


def d_weight_ratio(gamma: float, R: float, mass_worst: float) -> float:
    """The D copies' total weight over the B copies': ``κ |d_w| / |d_ρ| =
    γR|d_w| / (1-γ+γR - γR|d_w|)`` (``κ`` of ``targets.d_term_coefficient`` at
    ``|d_ρ| = |d_w|``), since each group's sample average estimates its visitation
    normalised to mass 1."""
    return float(d_term_coefficient(gamma, R, mass_worst, mass_worst))


class RobustPPO(Algorithm):
    """Robust PPO (``algo=robust_ppo``) and PPO (``algo=ppo``, ``train_R = 0``)."""

    def __init__(self, env: BatchedEnv, cfg: PPOConfig, model: Any, seed: int) -> None:
        self.env, self.cfg = env, cfg
        self.R, self.sigma = cfg.train_R, cfg.train_sigma
        self.gamma = float(env.gamma)
        self.device = env.device
        self.actions = action_space(env.action_space)
        self.continuous = self.actions.continuous
        self.index_input = isinstance(env.observation_space, gym.spaces.Discrete)
        self.policy, self.critic = self._modules(env, model, seed)
        params = list(self.policy.parameters()) + list(self.critic.parameters())
        self.optimizer = torch.optim.Adam(params, lr=cfg.learning_rate, eps=1e-5)
        self.collector = Collector(env, cfg.n_envs, env.generator)
        self.scaler = (RewardScaler(cfg.n_envs, self.gamma, self.device)
                       if cfg.normalize_reward else None)
        exhaustive = cfg.worst_over == "all" or (cfg.worst_over == "auto"
                                                 and isinstance(env, Enumerable))
        if exhaustive and not isinstance(env, Enumerable):
            raise ValueError("worst_over=all needs an env that enumerates its states")
        if cfg.mu == "uniform" and not isinstance(env, Enumerable):
            raise ValueError("mu=uniform needs an env that enumerates its states (tabular)")
        self.memory = WorstStateMemory(env, None if exhaustive else cfg.memory_size,
                                       env.generator)
        n_d = round(cfg.d_share * cfg.n_envs)
        self.use_d = cfg.d_term and self.R > 0.0 and 0 < n_d < cfg.n_envs
        self.d_rows = torch.zeros(cfg.n_envs, dtype=torch.bool, device=self.device)
        if self.use_d:
            self.d_rows[-n_d:] = True
        self.worst = 0.0  # m, in the critic's (scaled) units
        self.d_starts: Tensor | None = None  # (states, weights) nature may send a D copy to
        self.d_probs: Tensor | None = None
        self.d_mass = 0.0  # Σ of the soft-min weights on states (1 hard, 0 when ⊥ is worst)
        self.steps, self.wall = 0, 0.0
        self._d_was_active = False
        self._table: Tensor | None = None  # π over every state (index observations)

    # ------------------------------------------------------------------ set-up
    def _modules(self, env: BatchedEnv, model: Any, seed: int) -> tuple[Policy, ValueNet]:
        n_in = obs_dim(env.observation_space)
        dtype = getattr(torch, str(model.dtype))
        box, n_actions = self.actions.box, self.actions.n
        with torch.random.fork_rng(devices=[]):  # initialisation from the seed only
            torch.manual_seed(seed)
            policy = make_policy("mlp", n_in, n_actions, tuple(model.policy_hidden),
                                 model.activation, dtype, index_input=self.index_input,
                                 box=box, gaussian_mean=model.gaussian_mean)
            orthogonal_init(policy, float(model.policy_head_scale))
            critic = ValueNet(n_in, tuple(model.critic_hidden), model.activation, dtype,
                              self.index_input)
            orthogonal_init(critic, 1.0)
        if isinstance(policy, SquashedGaussianPolicy):
            raise ValueError("model.gaussian_mean=squashed is SAC's policy (algo=sac or "
                             "robust_sac); robust_ppo's Gaussian mean is linear or tanh")
        if self.cfg.normalize_obs and not self.index_input:
            policy.normalize_observations(10.0)
        if isinstance(policy, GaussianPolicy):
            with torch.no_grad():
                policy.log_std.fill_(self.cfg.log_std_init)
        return policy.to(self.device), critic.to(self.device)

    # ------------------------------------------------------------------ pieces
    def values(self, obs: Tensor) -> Tensor:
        """The critic's ``V`` of raw observations (through the policy's normaliser)."""
        return self.critic(self.policy.inputs(obs))

    def state_values(self, states: Tensor) -> Tensor:
        with torch.no_grad():
            return self.values(self.env.observe(states))

    def _act(self, states: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if self._table is not None:  # index observations: one policy table per rollout
            probs = self._table[states]
            actions = torch.multinomial(probs, 1, generator=self.env.generator).squeeze(1)
            return actions, actions, probs.gather(1, actions[:, None]).squeeze(1).log()
        obs = self.env.observe(states)
        with torch.no_grad():
            if self.continuous:
                policy = self.policy
                assert isinstance(policy, GaussianPolicy)
                raw = policy.sample_raw(obs, self.env.generator)[0]
                return raw, policy.clip(raw), policy.log_prob(obs, raw)
            probs = self.policy.probs(obs)
            actions = torch.multinomial(probs, 1, generator=self.env.generator).squeeze(1)
            return actions, actions, probs.gather(1, actions[:, None]).squeeze(1).log()

    def _log_prob_entropy(self, obs: Tensor, actions: Tensor) -> tuple[Tensor, Tensor]:
        if self.continuous:
            policy = self.policy
            assert isinstance(policy, GaussianPolicy)
            entropy = (policy.log_std + 0.5 * math.log(2 * math.pi * math.e)).sum()
            return policy.log_prob(obs, actions), entropy.expand(obs.shape[0])
        policy = self.policy
        assert isinstance(policy, MLPPolicy)
        logits = torch.log_softmax(policy.logits(obs), dim=-1)
        log_prob = logits.gather(1, actions[:, None]).squeeze(1)
        return log_prob, -(logits.exp() * logits).sum(-1)

    def _refresh_worst(self) -> None:
        """Re-score the memory with the critic; ``m`` and the D copies' start states."""
        memory = self.memory
        memory.refresh(self.state_values)
        V = self.state_values(memory.states)
        can_terminate = bool(self.env.can_terminate)
        self.worst = float(soft_min(V, self.sigma, can_terminate))
        w = min_weights(V, self.sigma, can_terminate)
        self.d_mass = float(w.sum())
        self.d_starts = memory.states
        self.d_probs = w / self.d_mass if self.d_mass > 0 else None

    def _d_start(self, n: int) -> Tensor:
        assert self.d_starts is not None and self.d_probs is not None
        pick = torch.multinomial(self.d_probs, n, replacement=True,
                                 generator=self.env.generator)
        return self.d_starts[pick]

    def _frac(self, t: int) -> float:
        return max(0.0, 1.0 - t / max(self.cfg.iterations, 1))

    # ------------------------------------------------------------------ the estimator
    def advantages(self, rollout: Rollout, rewards: Tensor) -> tuple[Tensor, Tensor]:
        """Robust GAE(λ) advantages and λ-returns (T, B) of ``rollout`` with the current
        critic and ``m = self.worst`` (``rewards``: the rollout's, scaled or not)."""
        env = self.env
        T, B = rewards.shape
        with torch.no_grad():
            flat = lambda x: x.reshape(T * B, *x.shape[2:])  # noqa: E731
            V = self.values(env.observe(flat(rollout.states))).view(T, B).to(torch.float64)
            V_next = self.values(env.observe(flat(rollout.final_states))).view(T, B)
            deltas = td_errors(rewards.to(torch.float64), V, V_next.to(torch.float64),
                               rollout.terminated, self.gamma, self.R, self.worst)
        discount = split_discount(self.gamma, self.R)[1]
        adv = gae(deltas, rollout.ends, discount, self.cfg.gae_lambda)
        return adv, adv + V

    def sample_weights(self, rollout: Rollout) -> tuple[Tensor, float]:
        """Per-sample weights (T, B) making the batch's expected gradient ∝ ``B + κD``,
        and the D:B weight ratio used (0 when the D term is off)."""
        T, B = rollout.rewards.shape
        weights = torch.ones(T, B, dtype=torch.float64, device=self.device)
        if not self._d_active():
            return weights, 0.0
        ends = rollout.ends[:, self.d_rows]
        terminations = float((rollout.terminated[:, self.d_rows]).sum())
        restarts = float(ends.sum()) - terminations
        mass = 1.0 if not self.env.can_terminate else (restarts + 1.0) / (
            restarts + terminations + 1.0)  # |d_w|: the share of cycles not ended in ⊥
        ratio = d_weight_ratio(self.gamma, self.R, mass) * self.d_mass
        f = float(self.d_rows.float().mean())
        weights[:, ~self.d_rows] = 1.0 / ((1.0 - f) * (1.0 + ratio))
        weights[:, self.d_rows] = ratio / (f * (1.0 + ratio))
        return weights, ratio

    def _d_active(self) -> bool:
        return self.use_d and self.d_probs is not None

    # ------------------------------------------------------------------ one iteration
    def collect(self) -> Rollout:
        """One rollout. While nature's worst is a state, the D copies restart there at every
        episode end and w.p. ``1 - γ(1-R)`` per step (so their states follow ``d_{s*}``
        once they have run a few horizons; they are put there when D becomes active)."""
        col, steps = self.collector, self.cfg.n_steps
        gamma_r = split_discount(self.gamma, self.R)[1]
        discounted = self.cfg.state_weighting == "discounted"
        prob = torch.full((col.size,), (1.0 - gamma_r) if discounted else 0.0,
                          dtype=torch.float64, device=self.device)
        self._table = None
        if self.index_input and not self.continuous:
            with torch.no_grad():
                self._table = self.policy.matrix().detach()
        active = self._d_active()
        if active and not self._d_was_active:
            col.restart(self.d_rows, self._d_start(int(self.d_rows.sum())))
        self._d_was_active = active
        reset = self._mu_start if self.cfg.mu == "uniform" else None
        if active:
            prob[self.d_rows] = 1.0 - gamma_r
            return col.rollout(self._act, steps, prob, self.d_rows, self._d_start, reset)
        return col.rollout(self._act, steps, prob, reset=reset)

    def _mu_start(self, n: int) -> Tensor:
        """``n`` states from the uniform optimisation measure μ (exploring starts)."""
        env = self.env
        assert isinstance(env, Enumerable)
        uniform = torch.ones(env.n_states, dtype=torch.float64, device=self.device)
        return env.sample_states(uniform, n)

    def update(self, t: int) -> dict[str, float]:
        cfg = self.cfg
        started = time.perf_counter()
        frac = self._frac(t)
        lr = cfg.learning_rate * (frac if cfg.lr_schedule == "linear" else 1.0)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        clip = cfg.clip_range * (frac if cfg.clip_schedule == "linear" else 1.0)
        # ROLLOUT: B copies for T steps with the current policy (normaliser frozen)
        rollout = self.collect()
        T, B = rollout.rewards.shape
        self.steps += T * B
        flat_states = rollout.states.reshape(T * B, *rollout.states.shape[2:])
        if self.R > 0.0:  # WORST VALUE: m (and the next D starts) from the refreshed memory
            keep = torch.randperm(T * B, generator=self.env.generator, device=self.device)
            self.memory.add(flat_states[keep[: cfg.memory_size]])
            self._refresh_worst()
        rewards = rollout.rewards if self.scaler is None else self.scaler(rollout.rewards,
                                                                          rollout.ends)
        # ESTIMATE: robust GAE, λ-returns, the B/D weights; LEARN: PPO's epochs
        advantages, returns = self.advantages(rollout, rewards)
        weights, ratio = self.sample_weights(rollout)
        metrics = self._learn(rollout, advantages, returns, weights, clip)
        norm = self.policy._modules.get("obs_norm")
        if isinstance(norm, ObservationNormalizer):  # moves after the update (fixed for the ratio)
            norm.update(self.env.observe(flat_states))
        self.wall += time.perf_counter() - started
        metrics.update({"charts/total_env_steps": float(self.steps), "charts/learning_rate": lr,
                        "charts/SPS": self.steps / max(self.wall, 1e-9),
                        "robust/V_star": self.worst, "robust/kappa": ratio,
                        "robust/D_share": float(self.d_rows.float().mean()) if ratio else 0.0})
        if rollout.episode_returns.numel():
            metrics["charts/episodic_return"] = float(rollout.episode_returns.mean())
            metrics["charts/episodic_length"] = float(rollout.episode_lengths.double().mean())
        return metrics

    def _learn(self, rollout: Rollout, advantages: Tensor, returns: Tensor, weights: Tensor,
               clip: float) -> dict[str, float]:
        """PPO's epochs of minibatch steps on the clipped surrogate (SB3's ``train``)."""
        cfg, env = self.cfg, self.env
        T, B = advantages.shape
        n = T * B
        dtype = self.policy.dtype
        obs = env.observe(rollout.states.reshape(n, *rollout.states.shape[2:]))
        actions = rollout.actions.reshape(n, *rollout.actions.shape[2:])
        old_log_prob = rollout.log_probs.reshape(n).to(dtype)
        adv, ret = advantages.reshape(n).to(dtype), returns.reshape(n).to(dtype)
        w = weights.reshape(n).to(dtype)
        batch = min(cfg.batch_size, n)
        stats: dict[str, list[float]] = {k: [] for k in
                                         ("policy", "value", "entropy", "kl", "clipfrac")}
        for _ in range(cfg.n_epochs):
            order = torch.randperm(n, generator=env.generator, device=self.device)
            for start in range(0, n - batch + 1, batch):
                idx = order[start:start + batch]
                log_prob, entropy = self._log_prob_entropy(obs[idx], actions[idx])
                log_ratio = log_prob - old_log_prob[idx]
                ratio = log_ratio.exp()
                a = adv[idx]
                if cfg.normalize_advantage and batch > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                surrogate = clipped_surrogate(ratio, a, clip)
                policy_loss = -(w[idx] * surrogate).mean()
                value_loss = 0.5 * (self.values(obs[idx]) - ret[idx]).square().mean()
                entropy_mean = entropy.mean()
                loss = policy_loss + cfg.vf_coef * value_loss \
                    - cfg.ent_coef * entropy_mean
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(
                    [p for g in self.optimizer.param_groups for p in g["params"]],
                    cfg.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    stats["policy"].append(float(policy_loss))
                    stats["value"].append(float(value_loss))
                    stats["entropy"].append(float(entropy_mean))
                    stats["kl"].append(float(((ratio - 1) - log_ratio).mean()))
                    stats["clipfrac"].append(float(((ratio - 1).abs() > clip).double().mean()))
        with torch.no_grad():
            v = self.values(obs)
            explained = 1.0 - float((ret - v).var() / ret.var().clamp_min(1e-12))
        mean = lambda xs: float(np.mean(xs)) if xs else 0.0  # noqa: E731
        return {"losses/policy_loss": mean(stats["policy"]),
                "losses/value_loss": mean(stats["value"]),
                "losses/entropy": mean(stats["entropy"]), "losses/approx_kl": mean(stats["kl"]),
                "losses/clipfrac": mean(stats["clipfrac"]),
                "losses/explained_variance": explained}

    # ------------------------------------------------------------------ interface
    def env_steps(self) -> int:
        return self.steps

    def worst_states(self) -> Tensor:
        """The worst-state memory, nature's candidates for the evaluator."""
        return self.memory.states

    def tables(self) -> dict[str, Tensor]:
        if not isinstance(self.env, Enumerable) or self.continuous:
            return {}
        with torch.no_grad():
            return {"policy": policy_table(self.policy, self.env).detach().to(torch.float64)
                    .cpu()}

    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict(), "critic": self.critic.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "collector": self.collector.state_dict(),
                "scaler": None if self.scaler is None else self.scaler.state_dict(),
                "memory": self.memory.state_dict(), "steps": self.steps, "wall": self.wall,
                "worst": [self.worst, self.d_mass], "d_starts": self.d_starts,
                "d_probs": self.d_probs, "d_was_active": self._d_was_active}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.collector.load_state_dict(state["collector"])
        if self.scaler is not None:
            self.scaler.load_state_dict(state["scaler"])
        self.memory.load_state_dict(state["memory"])
        self.steps, self.wall = int(state["steps"]), float(state["wall"])
        self.worst, self.d_mass = (float(x) for x in state["worst"])
        self.d_starts, self.d_probs = state["d_starts"], state["d_probs"]
        self._d_was_active = bool(state["d_was_active"])
