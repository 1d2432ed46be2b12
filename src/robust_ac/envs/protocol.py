"""What a model-free learner may ask of an environment (docs/method.md §5): the batched protocol.

A *state* is a tensor row (first dimension = the batch) that can be stored, indexed,
concatenated and put back: a tabular env's states are indices (B,), a classic-control env's
are float64 rows (B, d + 1) holding the physical state and, last, the elapsed steps of the
episode (so a stored state keeps its clock); a ``Perturbable`` env's rows may also carry
their physical parameters, before the clock (so a stored state keeps its physics).
``observe`` maps states to what the networks see.

Learners (robust TD, the sampler, the actor-critic algorithms) get an object with this
interface and nothing else; every exact quantity belongs to the evaluator.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import gymnasium as gym
import torch
from torch import Tensor


class Transition(NamedTuple):
    """One step of every copy.

    ``next_states`` is where each copy continues: its successor, or a fresh ``s0 ~ ρ`` where
    the episode ended (terminated or truncated). ``final_states`` is the successor before
    that reset: equal to ``next_states`` where the episode goes on, the state to bootstrap
    from where it was truncated (a time limit is not termination), meaningless where it
    terminated (the terminal outcome ⊥ has value 0).
    """

    next_states: Tensor
    rewards: Tensor  # (B,) float64
    terminated: Tensor  # (B,) bool
    truncated: Tensor  # (B,) bool
    final_states: Tensor


@runtime_checkable
class BatchedEnv(Protocol):
    """A batch of copies of one environment, stepped as tensors (docs/method.md §5).

    ``observation_space`` and ``action_space`` are one copy's gymnasium spaces; ``obs_dim``
    is the width of ``observe``'s rows for a ``Box`` observation space (for a ``Discrete``
    one, ``observe`` returns the indices and networks one-hot encode them).
    ``can_terminate``: whether an episode can end in ⊥ (then ⊥ is one of nature's choices).
    ``generator`` is the only source of randomness of ``reset`` and ``step``.
    """

    @property
    def gamma(self) -> float: ...

    @property
    def can_terminate(self) -> bool: ...

    @property
    def observation_space(self) -> gym.Space: ...

    @property
    def action_space(self) -> gym.Space: ...

    generator: torch.Generator  # settable: an evaluator may lend the env its own

    @property
    def device(self) -> torch.device: ...

    def reset(self, size: int) -> Tensor:
        """``size`` initial states ``s0 ~ ρ``."""
        ...

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        """One nominal transition of every copy (see ``Transition``)."""
        ...

    def observe(self, states: Tensor) -> Tensor:
        """What the networks see of ``states``: indices (B,) or features (B, obs_dim)."""
        ...


@runtime_checkable
class Enumerable(Protocol):
    """A ``BatchedEnv`` whose states can all be listed (a tabular env): the worst-state
    memory may then hold every state, which makes it exactly the paper's Alg. 3."""

    @property
    def n_states(self) -> int: ...

    @property
    def rho(self) -> Tensor:
        """The initial distribution over ``all_states()``."""
        ...

    def all_states(self) -> Tensor:
        """Every state, in index order."""
        ...

    def sample_states(self, weights: Tensor, size: int) -> Tensor:
        """``size`` i.i.d. states from the distribution ``weights`` over ``all_states()``."""
        ...


@runtime_checkable
class TwoPlayerEnv(BatchedEnv, Enumerable, Protocol):
    """A tabular ``BatchedEnv`` with RARL's two-player step (paper §7.4): with probability
    ``adversary_prob`` each copy moves to its adversary's chosen state instead."""

    def step(self, states: Tensor, actions: Tensor, adversary_states: Tensor | None = None,
             adversary_prob: float = 0.0) -> Transition: ...


@runtime_checkable
class Perturbable(BatchedEnv, Protocol):
    """A ``BatchedEnv`` whose physical parameters can be moved, per copy (perturbation
    studies: ``robust_ac.evaluation.perturbed``).

    The physics travels with the state: ``with_physics`` makes rows that carry their own
    parameter values, which they keep however the batch is sliced, re-ordered or
    concatenated, stored and put back, and through the fresh start of an ended episode.
    ``params`` are the env's own values (what plain rows, and ``reset``'s, are stepped with),
    ``nominal_params`` the env's nominal (unperturbed) values.
    """

    @property
    def param_names(self) -> tuple[str, ...]: ...

    @property
    def nominal_params(self) -> dict[str, float]: ...

    @property
    def params(self) -> dict[str, float]: ...

    def with_physics(self, states: Tensor, **params: float | Tensor) -> Tensor:
        """``states`` as rows carrying the given parameters (floats or per-copy ``(B,)``
        tensors; each other one as the row had it); ``ValueError`` for a value the env does
        not allow."""
        ...

    def physics(self, states: Tensor) -> dict[str, Tensor]:
        """Each row's parameter values, ``(B,)`` per name."""
        ...

    def perturbed(self, **params: float) -> Perturbable:
        """A new env like this one (discount, device, time limit) whose own parameters are
        ``params`` (every other one as this env's), with a generator of its own."""
        ...


def obs_dim(space: gym.Space) -> int:
    """The input width of a network over observations of ``space`` (one-hot for Discrete)."""
    if isinstance(space, gym.spaces.Discrete):
        return int(space.n)
    if isinstance(space, gym.spaces.Box):
        return int(torch.Size(space.shape).numel())
    raise ValueError(f"observation space {space} is not supported (Discrete or Box)")
