"""One collection path: every learner steps the env here.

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

``Collector.chains`` steps the same copies as SARSA chains, one transition at a time, for
robust TD (paper Alg. 3): each copy carries its next action, drawn at the successor right
after the step, which is also the transition's bootstrap action (a fresh one at the final
state where a time limit cut the episode); restarts put copies at states from ``start``.
``horizon_rollout`` runs trajectories of given lengths from given states without resets
(the geometric-horizon trajectories of Alg. 4 and the vine's rollouts).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import NamedTuple

import torch
from torch import Tensor

from robust_ac.envs.protocol import BatchedEnv, Transition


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


class ChainStep(NamedTuple):
    """One transition of every chain (B copies) of ``Collector.chains``."""

    states: Tensor  # (B, ...) s
    actions: Tensor  # (B, ...) a, as the chains behaved
    rewards: Tensor  # (B,)
    terminated: Tensor  # (B,) bool: s' is ⊥ (value 0)
    next_states: Tensor  # (B, ...) s' to bootstrap from: the final state where truncated
    next_actions: Tensor  # (B, ...) a' ~ π(.|s') (π's, not the behaviour's)


# states -> (actions given to the rollout, actions the env executes, log-probabilities)
ActionRule = Callable[[Tensor], tuple[Tensor, Tensor, Tensor]]


class Collector:
    """``size`` copies of ``env``, started from ρ (or at ``states``) and kept between
    rollouts."""

    def __init__(self, env: BatchedEnv, size: int, generator: torch.Generator,
                 states: Tensor | None = None) -> None:
        self.env, self.size, self.generator = env, int(size), generator
        self.states = env.reset(self.size) if states is None else states
        self._finished: list[tuple[Tensor, Tensor]] = []
        self._return = torch.zeros(self.size, dtype=torch.float64, device=env.device)
        self._length = torch.zeros(self.size, dtype=torch.long, device=env.device)
        self._from_rho = torch.ones(self.size, dtype=torch.bool, device=env.device)

    def episode_state(self) -> tuple[Tensor, Tensor]:
        """The running undiscounted return and length of every copy's episode (copies)."""
        return self._return.clone(), self._length.clone()

    def set_episode_state(self, returns: Tensor, lengths: Tensor) -> None:
        """Restore what ``episode_state`` returned (on the env's device)."""
        device = self.states.device
        self._return, self._length = returns.to(device), lengths.to(device)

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

    def chains(self, sample: Callable[[Tensor], Tensor], steps: int,
               behave: Callable[[Tensor], Tensor] | None = None, restart: float = 0.0,
               start: Callable[[int], Tensor] | None = None,
               visit: Callable[[Tensor], None] | None = None) -> Iterator[ChainStep]:
        """``steps`` transitions of every copy, one ``ChainStep`` at a time (robust TD's
        chains; the consumer learns from each before the chains move on).

        ``sample(states)`` draws ``a ~ π``; the chains act with ``behave(a)`` (e.g. ε-uniform
        exploration; default π's own). Each call starts by drawing the actions at the
        current states. After a step the next actions are drawn at the successors; where a
        time limit cut the episode the transition bootstraps from ``final_states`` with a
        fresh draw there. Then, with probability ``restart`` per copy, a copy moves to a
        state of ``start(size)`` (drawn for every copy, kept where the coin says; a
        truncation: the transition just yielded bootstraps as usual) with a fresh action;
        ``visit`` sees the states the chains go on from (e.g. ``WorstStateMemory.add``).
        Episode statistics count every episode that ends, from its copy's last reset or
        restart (``take_episodes``).
        """
        env, gen, B = self.env, self.generator, self.size
        act = behave if behave is not None else (lambda a: a)
        s = self.states
        a = act(sample(s))
        for _ in range(steps):
            # ENV STEP: one nominal transition per chain, a' ~ π(.|s')
            tr = env.step(s, a)
            s_next = tr.next_states
            a_next = sample(s_next)
            boot_s, boot_a = s_next, a_next
            if bool(tr.truncated.any()):  # bootstrap from the pre-reset successor
                cut = tr.truncated
                boot_s = torch.where(_rows(cut, s_next), tr.final_states, s_next)
                boot_a = torch.where(_rows(cut, a_next), sample(boot_s), a_next)
            yield ChainStep(s, a, tr.rewards, tr.terminated, boot_s, boot_a)
            # EPISODE STATISTICS: undiscounted return and length of the episodes that ended
            self._return += tr.rewards
            self._length += 1
            done = tr.terminated | tr.truncated
            if bool(done.any()):
                self._finished.append((self._return[done], self._length[done]))
                self._return = self._return.masked_fill(done, 0.0)
                self._length = self._length.masked_fill(done, 0)
            # RESTARTS: w.p. ``restart`` a chain goes on from a state of ``start``
            if restart > 0.0:
                assert start is not None
                u = torch.rand(B, generator=gen, device=s.device, dtype=torch.float64)
                jump = u < restart
                fresh = start(B)
                fresh_a = sample(fresh)
                self._return = self._return.masked_fill(jump, 0.0)
                self._length = self._length.masked_fill(jump, 0)
                s_next = torch.where(_rows(jump, s_next), fresh, s_next)
                a_next = torch.where(_rows(jump, a_next), fresh_a, a_next)
            if visit is not None:
                visit(s_next)
            s, a = s_next, act(a_next)
            self.states = s

    def take_episodes(self) -> tuple[Tensor, Tensor]:
        """Returns and lengths (E,) of the episodes ``chains`` saw end since the last call."""
        done, self._finished = self._finished, []
        if not done:
            empty = torch.zeros(0, dtype=torch.float64, device=self.env.device)
            return empty, empty.long()
        return torch.cat([r for r, _ in done]), torch.cat([n for _, n in done])

    def state_dict(self) -> dict[str, Tensor]:
        return {"states": self.states.clone(), "return": self._return.clone(),
                "length": self._length.clone(), "from_rho": self._from_rho.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.states = state["states"].to(self.env.device)
        self._return = state["return"].to(self.env.device)
        self._length = state["length"].to(self.env.device)
        self._from_rho = state["from_rho"].to(self.env.device)


def horizon_rollout(env: BatchedEnv, act: Callable[[int, Tensor, Tensor], Tensor],
                    starts: Tensor, horizons: Tensor,
                    on_step: Callable[[Tensor, Transition], None] | None = None
                    ) -> tuple[Tensor, Tensor, int]:
    """Run copy ``i`` from ``starts[i]`` for ``horizons[i]`` nominal steps, or until it
    terminates; the copies still running at a step advance as one batch (one Python loop
    over time steps). A time limit does not stop a copy (its horizon is the caller's): it
    goes on from ``Transition.final_states``; nothing is reset.

    ``act(t, states, rows)`` gives the actions of the running copies ``rows`` (indices into
    the batch, ascending) at step ``t``; ``on_step(rows, transition)``, if given, sees each
    step. Returns ``(S_T, alive, transitions)``: the last states, whether each copy is still
    alive (not terminated) and the number of simulated transitions.
    """
    state = starts.clone()
    alive = torch.ones(starts.shape[0], dtype=torch.bool, device=starts.device)
    transitions = 0
    t_max = int(horizons.max()) if horizons.numel() else 0
    for t in range(t_max):
        rows = torch.nonzero(alive & (horizons > t)).squeeze(1)
        if rows.numel() == 0:
            break
        s = state[rows]
        step = env.step(s, act(t, s, rows))
        state[rows] = step.final_states
        alive[rows] = ~step.terminated
        transitions += rows.numel()
        if on_step is not None:
            on_step(rows, step)
    return state, alive, transitions


def _rows(mask: Tensor, like: Tensor) -> Tensor:
    """``mask`` (B,) broadcast over the trailing dimensions of a state batch ``like``."""
    return mask.view(-1, *([1] * (like.ndim - 1)))
