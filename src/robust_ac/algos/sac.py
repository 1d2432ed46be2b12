"""Robust SAC: soft actor-critic on the R-contaminated soft Bellman operator (Box actions).

SAC (Haarnoja et al. 2018, as SB3's ``SAC`` and CleanRL's ``sac_continuous_action.py``): a
tanh-squashed Gaussian actor, twin Q critics with Polyak-averaged targets, the entropy
coefficient α tuned to a target entropy ``-dim(A)``, a replay buffer and a number of gradient
steps per env step. The robust change is the critic's target (``robust_ac.targets``)::

    y = r + γR m + γ(1-R)(1 - terminated)(min_i Q̄_i(s', a') - α log π(a'|s'))

with ``m`` nature's worst soft value: the minimum (σ soft-min at finite ``train_sigma``) over
the worst-state memory of ``V̄(s) = E_a[min_i Q̄_i(s, a) - α log π(a|s)]`` (``value_samples``
draws), and ⊥ (value 0) among nature's choices where the env can terminate. The robust
Bellman operator of R-contamination is a γ-contraction and (s, a)-rectangular, so soft
policy iteration on this Q is robust soft policy iteration (docs/method.md §8). The B copies
are stepped together (one ``Collector`` step), their transitions pushed into the buffer,
then ``gradient_steps`` x B gradient steps follow. ``train_R = 0`` is SAC.
"""

from __future__ import annotations

import copy
import math
import time
from typing import Any

import gymnasium as gym
import torch
from torch import Tensor, nn

from robust_ac.actions import action_space
from robust_ac.algos.base import Algorithm
from robust_ac.collector import Collector
from robust_ac.config import SACConfig
from robust_ac.critics import TwinQ
from robust_ac.envs.protocol import BatchedEnv, Enumerable, obs_dim
from robust_ac.losses import polyak_update
from robust_ac.nets import one_hot, scale_policy_head
from robust_ac.policies import SquashedGaussianPolicy, make_policy
from robust_ac.replay import ReplayBuffer
from robust_ac.targets import soft_q_target
from robust_ac.uncertainty import soft_min
from robust_ac.worst_states import WorstStateMemory

STAT_KEYS = ("losses/qf1_loss", "losses/qf2_loss", "losses/qf1_values", "losses/actor_loss",
             "losses/alpha", "losses/alpha_loss", "losses/entropy")


class RobustSAC(Algorithm):
    """Robust SAC (``algo=robust_sac``) and SAC (``algo=sac``, ``train_R = 0``)."""

    def __init__(self, env: BatchedEnv, cfg: SACConfig, model: Any, seed: int) -> None:
        space = env.action_space
        if not isinstance(space, gym.spaces.Box):
            raise ValueError(f"{cfg.name} needs a Box action space, this env's is {space}: "
                             "use algo=robust_ppo")
        actions = action_space(space)
        if model.gaussian_mean != "squashed":
            raise ValueError(f"{cfg.name}'s policy is the tanh-squashed Gaussian: "
                             "model.gaussian_mean=squashed")
        self.env, self.cfg = env, cfg
        self.R, self.sigma = cfg.train_R, cfg.train_sigma
        self.gamma = float(env.gamma)
        self.device = env.device
        self.index_input = isinstance(env.observation_space, gym.spaces.Discrete)
        self.n_obs = obs_dim(env.observation_space)
        self.n_actions = actions.n
        self.dtype = getattr(torch, str(model.dtype))
        box = actions.box
        with torch.random.fork_rng(devices=[]):  # initialisation from the seed only
            torch.manual_seed(seed)
            policy = make_policy("mlp", self.n_obs, self.n_actions, tuple(model.policy_hidden),
                                 model.activation, self.dtype, index_input=self.index_input,
                                 box=box, gaussian_mean="squashed")
            scale_policy_head(policy, float(model.policy_head_scale))
            self.critic = TwinQ(self.n_obs, self.n_actions, tuple(model.critic_hidden),
                                model.activation, self.dtype).to(self.device)
        assert isinstance(policy, SquashedGaussianPolicy)
        self.policy: SquashedGaussianPolicy = policy.to(self.device)
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(cfg.ent_coef_init), dtype=self.dtype,
                                      device=self.device, requires_grad=True)
        self.target_entropy = -float(self.n_actions)
        lr = cfg.learning_rate
        # fused: one kernel per step (the same update as the loop over tensors)
        self.actor_opt = torch.optim.Adam(self.policy.parameters(), lr=lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=lr, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=lr, fused=True)
        self.buffer = ReplayBuffer(cfg.buffer_size)
        self.collector = Collector(env, cfg.n_envs, env.generator)
        exhaustive = cfg.worst_over == "all" or (cfg.worst_over == "auto"
                                                 and isinstance(env, Enumerable))
        if exhaustive and not isinstance(env, Enumerable):
            raise ValueError("worst_over=all needs an env that enumerates its states")
        self.memory = WorstStateMemory(env, None if exhaustive else cfg.memory_size,
                                       env.generator)
        self.worst = 0.0  # m, nature's worst soft value under the target critics
        self.steps = 0  # env transitions
        self.updates = 0  # gradient steps
        self.owed = 0.0  # gradient steps due but not yet taken (fractional gradient_steps x B)
        self.since_refresh = -1  # gradient steps since m was computed (-1: never)
        self.wall = 0.0

    # ------------------------------------------------------------------ pieces
    def features(self, obs: Tensor) -> Tensor:
        """What the critics see of observations: one-hot for index observations."""
        return one_hot(obs, self.n_obs, self.dtype) if self.index_input else obs.to(self.dtype)

    def _obs(self, states: Tensor) -> Tensor:
        obs = self.env.observe(states)
        return obs if self.index_input else obs.to(self.dtype)

    def _act(self, states: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """The collector's action rule: uniform in the Box before ``learning_starts``, then a
        draw from π. Returns the normalised action (stored) and the Box action (executed)."""
        B = states.shape[0]
        if self.steps < self.cfg.learning_starts:
            y = torch.rand((B, self.n_actions), generator=self.env.generator,
                           dtype=self.dtype, device=self.device) * 2.0 - 1.0
        else:
            with torch.no_grad():
                y = self.policy.rsample(self._obs(states), self.env.generator)[0][0]
        return y, self.policy.to_box(y), torch.zeros(B, dtype=self.dtype, device=self.device)

    def soft_values(self, states: Tensor, critic: nn.Module | None = None) -> Tensor:
        """``V̄(s) = E_a[min_i Q̄_i(s, a) - α log π(a|s)]`` (B,), a Monte-Carlo average over
        ``value_samples`` draws of π, under the target critics by default; no gradient."""
        critic = self.target if critic is None else critic
        k = self.cfg.value_samples
        with torch.no_grad():
            obs = self._obs(states)
            y, log_prob = self.policy.rsample(obs, self.env.generator, k)  # (K, B, d), (K, B)
            feats = self.features(obs).unsqueeze(0).expand(k, *obs.shape[:1], -1)
            q = critic(feats.reshape(-1, feats.shape[-1]), y.reshape(-1, self.n_actions))
            soft = q.min(dim=0).values.view(k, -1) - self.log_alpha.exp() * log_prob
            return soft.mean(0)

    def refresh_worst(self) -> None:
        """Re-score the memory with ``V̄`` and set ``m`` (with ⊥ where the env can end)."""
        self.memory.refresh(self.soft_values)
        V = self.soft_values(self.memory.states).to(torch.float64)
        self.worst = float(soft_min(V, self.sigma, bool(self.env.can_terminate)))
        self.since_refresh = 0

    # ------------------------------------------------------------------ one gradient step
    def gradient_step(self) -> Tensor:
        """SB3's ``SAC.train`` for one batch: α, then the critics on the robust target, then
        the actor on the updated critics, then the Polyak step. Returns ``STAT_KEYS``'s
        values (a tensor, no gradient)."""
        cfg, gen = self.cfg, self.env.generator
        obs, actions, rewards, next_obs, terminated = self.buffer.sample(cfg.batch_size,
                                                                         gen)
        feats, next_feats = self.features(obs), self.features(next_obs)
        # ALPHA: the entropy coefficient towards the target entropy
        y_pi, log_pi = self.policy.rsample(obs, gen)
        y_pi, log_pi = y_pi[0], log_pi[0]
        alpha_loss = -(self.log_alpha * (log_pi.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        alpha = self.log_alpha.detach().exp()
        # CRITICS: the robust soft-Q target from the target critics
        with torch.no_grad():
            y_next, log_next = self.policy.rsample(next_obs, gen)
            target = soft_q_target(rewards, self.target(next_feats, y_next[0]), log_next[0],
                                   terminated, alpha, self.gamma, self.R, self.worst)
        q = self.critic(feats, actions)
        qf_losses = (q - target).square().mean(dim=1)  # (members,)
        critic_loss = 0.5 * qf_losses.sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        # ACTOR: maximise min_i Q_i(s, a) - α log π(a|s) through the reparameterised draw
        q_pi = self.critic(feats, y_pi).min(dim=0).values
        actor_loss = (alpha * log_pi - q_pi).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=list(self.policy.parameters()))
        self.actor_opt.step()
        # TARGETS: Polyak averaging
        polyak_update(self.target, self.critic, cfg.tau)
        self.updates += 1
        self.since_refresh += 1
        return torch.stack([qf_losses[0], qf_losses[1], q[0].mean(), actor_loss, alpha,
                            alpha_loss, -log_pi.mean()]).detach()

    # ------------------------------------------------------------------ one iteration
    def update(self, t: int) -> dict[str, float]:
        """``n_steps`` collector steps of the B copies, each followed by its gradient steps
        (``gradient_steps`` per env transition, once ``learning_starts`` transitions are in)."""
        cfg = self.cfg
        started = time.perf_counter()
        B = self.collector.size
        stats = torch.zeros(len(STAT_KEYS), dtype=torch.float64, device=self.device)
        n_stats = 0
        returns, lengths = [], []
        for _ in range(cfg.n_steps):
            # COLLECT: one step of every copy into the replay buffer
            step = self.collector.rollout(self._act, 1)
            self.steps += B
            self.buffer.add(self._obs(step.states[0]), step.actions[0],
                            step.rewards[0].to(self.dtype), self._obs(step.final_states[0]),
                            step.terminated[0])
            returns.append(step.episode_returns)
            lengths.append(step.episode_lengths)
            if self.R > 0.0:
                self.memory.add(step.states[0])
            if self.steps < cfg.learning_starts:
                continue
            # LEARN: the gradient steps due (m re-computed every worst_every of them)
            self.owed += cfg.gradient_steps * B
            while self.owed >= 1.0:
                if self.R > 0.0 and (self.since_refresh < 0
                                     or self.since_refresh >= cfg.worst_every):
                    self.refresh_worst()
                stats += self.gradient_step().to(torch.float64)
                n_stats += 1
                self.owed -= 1.0
        self.wall += time.perf_counter() - started
        metrics = {"charts/total_env_steps": float(self.steps),
                   "charts/gradient_steps": float(self.updates),
                   "charts/SPS": self.steps / max(self.wall, 1e-9),
                   "robust/V_star": self.worst}
        if n_stats:
            metrics.update(zip(STAT_KEYS, (stats / n_stats).tolist(), strict=True))
        episodes = torch.cat(returns)
        if episodes.numel():
            metrics["charts/episodic_return"] = float(episodes.mean())
            metrics["charts/episodic_length"] = float(torch.cat(lengths).double().mean())
        return metrics

    # ------------------------------------------------------------------ interface
    def env_steps(self) -> int:
        return self.steps

    def worst_states(self) -> Tensor:
        """The worst-state memory, nature's candidates for the evaluator."""
        return self.memory.states

    def state_dict(self) -> dict[str, Any]:
        """Everything, the replay buffer included: a resumed run continues bit for bit."""
        return {"policy": self.policy.state_dict(), "critic": self.critic.state_dict(),
                "target": self.target.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "actor_opt": self.actor_opt.state_dict(),
                "critic_opt": self.critic_opt.state_dict(),
                "alpha_opt": self.alpha_opt.state_dict(), "buffer": self.buffer.state_dict(),
                "collector": self.collector.state_dict(), "memory": self.memory.state_dict(),
                "counters": [self.steps, self.updates, self.since_refresh],
                "floats": [self.owed, self.worst, self.wall]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.target.load_state_dict(state["target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.buffer.load_state_dict(state["buffer"])
        self.collector.load_state_dict(state["collector"])
        self.memory.load_state_dict(state["memory"])
        self.steps, self.updates, self.since_refresh = (int(x) for x in state["counters"])
        self.owed, self.worst, self.wall = (float(x) for x in state["floats"])
