"""One collection path: a batch of copies stepped for T steps into a time-major rollout.

``Collector`` owns the copies' current states across rollouts (as SB3's
``collect_rollouts`` keeps ``_last_obs``), steps them with a given action rule and returns
``Rollout`` arrays of shape (T, B, ...). A time-limit end is marked ``truncated`` and keeps
its ``final_states`` for bootstrapping (a time limit is not termination). Besides the env's
own resets from ρ, a copy may be *restarted*: with probability ``restart_prob`` per step
(a geometric horizon, treated as a truncation: it bootstraps) and, for the copies marked in
``custom``, at every episode end, from the states that ``start`` returns (e.g. the
worst-state memory's worst states: the D term of the robust gradient). Episode statistics
(undiscounted return, length) are kept for the episodes that started from ρ and ended on
their own (terminated or truncated by the env).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor

from robust_ac.envs.protocol import BatchedEnv


class Rollout(NamedTuple):
    """T steps of B copies, time-major."""

    states: Tensor  # (T, B, ...) the states acted in
    actions: Tensor  # (T, B, ...) as returned by the action rule (before any clipping)
    log_probs: Tensor  # (T, B)
    rewards: Tensor  # (T, B)
    terminated: Tensor  # (T, B) bool: the step ended in ⊥ (value 0)
    ends: Tensor  # (T, B) bool: the copy starts a new episode after this step
    final_states: Tensor  # (T, B, ...) the successor before any reset (bootstrap from it)
    episode_returns: Tensor  # (E,) undiscounted returns of the episodes from ρ that ended
    episode_lengths: Tensor  # (E,)


# states -> (actions given to the rollout, actions the env executes, log-probabilities)
ActionRule = Callable[[Tensor], tuple[Tensor, Tensor, Tensor]]


class Collector:
    """``size`` copies of ``env``, started from ρ and kept between rollouts."""

    def __init__(self, env: BatchedEnv, size: int, generator: torch.Generator) -> None:
        self.env, self.size, self.generator = env, int(size), generator
        self.states = env.reset(self.size)
        self._return = torch.zeros(self.size, dtype=torch.float64, device=env.device)
        self._length = torch.zeros(self.size, dtype=torch.long, device=env.device)
        self._from_rho = torch.ones(self.size, dtype=torch.bool, device=env.device)

    def restart(self, rows: Tensor, states: Tensor) -> None:
        """Put copies ``rows`` (bool mask or indices) at ``states`` now (not from ρ)."""
        self.states = self.states.clone()
        self.states[rows] = states
        self._return[rows], self._length[rows] = 0.0, 0
        self._from_rho[rows] = False

    def rollout(self, act: ActionRule, steps: int, restart_prob: Tensor | float = 0.0,
                custom: Tensor | None = None, start: Callable[[int], Tensor] | None = None,
                reset: Callable[[int], Tensor] | None = None) -> Rollout:
        """Step every copy ``steps`` times with ``act``; see the module docstring for
        ``restart_prob`` (per copy, or one for all), ``custom`` (B,) bool and ``start``
        (``n -> n`` states). ``reset``, if given, replaces the env's ρ for the other copies
        at every episode end and restart (an optimisation measure μ: exploring starts); their
        episodes then no longer count in the statistics (they did not start from ρ)."""
        env, gen, B = self.env, self.generator, self.size
        device = env.device
        prob = torch.as_tensor(restart_prob, dtype=torch.float64, device=device).expand(B)
        any_restart = bool((prob > 0).any())
        custom = (torch.zeros(B, dtype=torch.bool, device=device) if custom is None
                  or start is None else custom)
        if reset is not None:
            self._from_rho[:] = False
        out: dict[str, list[Tensor]] = {k: [] for k in
                                        ("states", "actions", "log_probs", "rewards",
                                         "terminated", "ends", "final_states")}
        returns: list[Tensor] = []
        lengths: list[Tensor] = []
        for _ in range(steps):
            states = self.states
            actions, executed, log_probs = act(states)
            tr = env.step(states, executed)
            ended = tr.terminated | tr.truncated
            restarted = ended & (custom if reset is None else torch.ones_like(custom))
            if any_restart:
                draw = torch.rand(B, generator=gen, dtype=torch.float64, device=device)
                restarted = restarted | ((draw < prob) & ~ended)
            nxt = tr.next_states
            self._return += tr.rewards.to(torch.float64)
            self._length += 1
            natural = ended & self._from_rho
            if bool(natural.any()):
                returns.append(self._return[natural].clone())
                lengths.append(self._length[natural].clone())
            if bool(restarted.any()):
                nxt = nxt.clone()
                to_custom = restarted & custom
                to_rho = restarted & ~custom
                if bool(to_custom.any()):
                    assert start is not None
                    nxt[to_custom] = start(int(to_custom.sum()))
                if bool(to_rho.any()):
                    nxt[to_rho] = (env.reset if reset is None else reset)(int(to_rho.sum()))
            new_episode = ended | restarted
            self._return = torch.where(new_episode, torch.zeros_like(self._return),
                                       self._return)
            self._length = torch.where(new_episode, torch.zeros_like(self._length),
                                       self._length)
            self._from_rho = torch.where(new_episode, ~custom & (reset is None),
                                         self._from_rho)
            for key, value in (("states", states), ("actions", actions),
                               ("log_probs", log_probs), ("rewards", tr.rewards),
                               ("terminated", tr.terminated), ("ends", new_episode),
                               ("final_states", tr.final_states)):
                out[key].append(value)
            self.states = nxt
        stacked = {k: torch.stack(v) for k, v in out.items()}
        empty = torch.zeros(0, dtype=torch.float64, device=device)
        return Rollout(**stacked,
                       episode_returns=torch.cat(returns) if returns else empty,
                       episode_lengths=torch.cat(lengths) if lengths else empty.long())

    def state_dict(self) -> dict[str, Tensor]:
        return {"states": self.states.clone(), "return": self._return.clone(),
                "length": self._length.clone(), "from_rho": self._from_rho.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.states = state["states"].to(self.env.device)
        self._return = state["return"].to(self.env.device)
        self._length = state["length"].to(self.env.device)
        self._from_rho = state["from_rho"].to(self.env.device)
