"""A batched tabular simulator: steps B copies of a ``TabularMDP`` at once, in torch.

It is the tabular implementation of the ``BatchedEnv`` protocol (``robust_ac.envs.protocol``):
states are indices, observations the indices themselves (networks one-hot encode them) or,
given a feature table, the rows of that table (e.g. Taxi's decoded row, column, passenger
and destination).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from robust_ac.envs.protocol import Transition
from robust_ac.mdp import TabularMDP


class BatchedSimulator:
    """Samples transitions of many copies of one tabular MDP with tensor ops only.

    ``features`` (n, k), if given, is what ``observe`` returns for each state (a ``Box``
    observation space); without it the observations are the state indices (``Discrete(n)``).

    Each ``(s, a)`` row keeps only its non-zero outcomes (the terminal outcome, index ``n``,
    included) as a compact cumulative table, so a step costs a gather and a ``searchsorted``
    over ``K`` = the largest number of outcomes of a row (1-2 on Taxi, ``n + 1`` on a dense
    Garnet). Randomness comes from ``generator`` only.
    """

    def __init__(self, mdp: TabularMDP, generator: torch.Generator | None = None,
                 device: str | torch.device = "cpu", features: Tensor | None = None) -> None:
        self.mdp = mdp
        self.gamma = mdp.gamma
        self.can_terminate = mdp.can_terminate
        self.device = torch.device(device)
        self.n_states = mdp.n_states
        self.rho = mdp.rho.to(self.device)
        self.action_space: gym.Space = gym.spaces.Discrete(mdp.n_actions)
        self.features: Tensor | None = None
        self.observation_space: gym.Space = gym.spaces.Discrete(mdp.n_states)
        if features is not None:
            features = torch.as_tensor(features, dtype=torch.float64)
            if features.ndim != 2 or features.shape[0] != mdp.n_states:
                raise ValueError(f"features must have shape ({mdp.n_states}, k), got "
                                 f"{tuple(features.shape)}")
            self.features = features.to(self.device)
            self.observation_space = gym.spaces.Box(float(features.min()), float(features.max()),
                                                    (features.shape[1],), np.float64)
        self.generator = generator if generator is not None else torch.Generator(self.device)
        n, A = mdp.n_states, mdp.n_actions
        P = mdp.P.numpy()
        outcomes = np.concatenate([P, (1.0 - P.sum(-1, keepdims=True)).clip(0)], axis=-1)
        outcomes[outcomes < 1e-12] = 0.0  # the tolerance of TabularMDP.can_terminate
        rows = outcomes.reshape(n * A, n + 1)
        K = int((rows > 0).sum(-1).max())
        # stable argsort on "is zero" keeps the non-zero outcomes first, in state order
        order = np.argsort(rows == 0, axis=-1, kind="stable")[:, :K]
        probs = np.take_along_axis(rows, order, axis=-1)
        cum = np.cumsum(probs, axis=-1)
        cum = cum / cum[:, -1:]  # exact 1 at the end, also over the zero padding
        valid = probs > 0
        last = valid.sum(-1, keepdims=True) - 1
        order = np.where(valid, order, np.take_along_axis(order, last, axis=-1))
        self._cum = torch.as_tensor(cum, dtype=torch.float64, device=self.device)
        self._next = torch.as_tensor(order, dtype=torch.long, device=self.device)
        self._reward = mdp.r.to(self.device).reshape(-1)
        self._rho_cum = torch.cumsum(mdp.rho.to(self.device), 0)
        self._rho_cum[-1] = 1.0
        self.n_states, self.n_actions, self.max_outcomes = n, A, K

    def _uniform(self, size: int) -> Tensor:
        return torch.rand(size, generator=self.generator, device=self.device,
                          dtype=torch.float64)

    def sample_states(self, weights: Tensor, size: int) -> Tensor:
        """``size`` i.i.d. states from the distribution ``weights`` (n,) (normalised here)."""
        cum = torch.cumsum(weights.to(self.device, torch.float64), 0)
        cum = cum / cum[-1]
        idx = torch.searchsorted(cum, self._uniform(size), right=True)
        return idx.clamp_(max=self.n_states - 1)

    def all_states(self) -> Tensor:
        """Every state index, in order."""
        return torch.arange(self.n_states, device=self.device)

    def observe(self, states: Tensor) -> Tensor:
        """The indices themselves, or their rows of the feature table."""
        return states if self.features is None else self.features[states]

    def reset(self, size: int) -> Tensor:
        """``size`` initial states ``s0 ~ rho``."""
        idx = torch.searchsorted(self._rho_cum, self._uniform(size), right=True)
        return idx.clamp_(max=self.n_states - 1)

    def step(self, states: Tensor, actions: Tensor, adversary_states: Tensor | None = None,
             adversary_prob: float = 0.0) -> Transition:
        """One transition of every copy (a ``Transition``; a tabular MDP never truncates).

        A terminated copy reports ``terminated=True`` and its next state is a fresh
        ``s0 ~ rho`` (auto-reset), so the batch always holds live states (``final_states``
        is that same valid index, meaningless for a terminated copy). With
        ``adversary_states`` (the RARL two-player mode), each copy instead moves to its
        adversary's chosen state with probability ``adversary_prob``.
        """
        row = states * self.n_actions + actions
        u = self._uniform(row.shape[0]).unsqueeze(1)
        # the count of cum <= u is searchsorted(right=True)'s index, and ~30x faster on rows
        j = (self._cum[row] <= u).sum(1, keepdim=True).clamp_(max=self.max_outcomes - 1)
        nxt = self._next[row].gather(1, j).squeeze(1)
        if adversary_states is not None and adversary_prob > 0.0:
            jump = self._uniform(row.shape[0]) < adversary_prob
            nxt = torch.where(jump, adversary_states, nxt)
        terminated = nxt == self.n_states
        done = terminated.nonzero().squeeze(1)
        if done.numel():  # fresh s0 ~ rho for the terminated copies only
            nxt = nxt.index_put((done,), self.reset(done.numel()))
        return Transition(nxt, self._reward[row], terminated, torch.zeros_like(terminated), nxt)
