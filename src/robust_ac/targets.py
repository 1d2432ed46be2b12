"""The R-contaminated target, nature's worst value V* and robust GAE (docs/method.md §6).

Under R-contamination the robust Bellman equation of a policy is
``V(s) = E[r + γ(1-R)(1 - term) V(s') + γR m]`` with ``m`` nature's worst value (the hard
min or σ soft-min over its choices: the states, and ⊥ with value 0 wherever the env can
terminate; the rule is ``robust_ac.uncertainty``'s ``soft_min`` / ``worst_choice``). That is
the nominal equation with the reward ``r' = r + γR m`` and the discount ``γ' = γ(1-R)``
(``contaminate``; the two shares of γ are ``split_discount``); the ``γR m`` part stays on a
terminating step, since nature can still redirect it. Every model-free robust target is the
plain formula fed with ``(r', γ')``: robust TD targets (``td_target``) and errors
(``td_errors``), robust GAE(λ), the vine's unrolled returns, the robust SAC target likewise.
``robust_ac.mdp`` keeps its own closed forms: it is the independent oracle.

``m`` itself comes from one provider, ``WorstValue``: ``V(s) = E_{a~π} Q(s, a)``
(``state_values``; for continuous actions a mean over Gaussian draws) over every state of a
tabular env, the states of the current batch, or the worst-state memory's candidates.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy, critic_table
from robust_ac.critics import Critic
from robust_ac.envs.protocol import BatchedEnv
from robust_ac.policies import GaussianPolicy, Policy
from robust_ac.uncertainty import check_sigma, soft_min
from robust_ac.worst_states import WorstStateMemory

WORST_OVER = ("all", "batch", "memory")
# memory mode: each TD update's V* is over the memory's 64 members lowest at its last refresh
# (the argmin of a critic that moves little within one run), not over all of W
WORST_CANDIDATES = 64
# V = E_π Q for continuous actions: Gaussian draws per state. One default (scoring the
# memory, the logged worst state, the sampler's V over W); robust TD's candidates take 4
# draws, held fixed for a whole TD run (their cost is paid at every update). Kept apart so
# that saved runs reproduce bit for bit (the draws come from the training generator).
VALUE_SAMPLES = 16
TD_VALUE_SAMPLES = 4


# ------------------------------------------------------------------ the contaminated step
def split_discount(gamma: float, R: float) -> tuple[float, float]:
    """``(γR, γ(1-R))``: the share of the discount nature redirects (the weight of ``m``)
    and the share the nominal kernel keeps (the contaminated discount ``γ'``)."""
    if not 0.0 <= R < 1.0:
        raise ValueError(f"R must lie in [0, 1), got {R}")
    return gamma * R, gamma * (1.0 - R)


def visitation_rate(gamma: float, R: float) -> float:
    """``c = 1-γ+γR``: the stopping probability of the geometric horizon whose end state is
    distributed as the contaminated visitation ``d_s`` (paper Theorem 3.2; Alg. 4)."""
    return 1.0 - gamma + gamma * R


def d_term_coefficient(gamma: float, R: float, mass_rho: Tensor | float,
                       mass_worst: Tensor | float) -> Tensor | float:
    """``κ = γR |d_ρ| / (1-γ+γR - γR |d_w|)``, the D term's weight in ``∇J = B + κ D``;
    ``γR/(1-γ)`` when neither visitation leaks (docs/method.md §4)."""
    return gamma * R * mass_rho / (visitation_rate(gamma, R) - gamma * R * mass_worst)


def contaminate(rewards: Tensor, gamma: float, R: float, worst: Tensor | float
                ) -> tuple[Tensor, float]:
    """``(r + γR m, γ(1-R))``: the R-contaminated reward and discount of a nominal step."""
    if not 0.0 <= R < 1.0:
        raise ValueError(f"R must lie in [0, 1), got {R}")
    return rewards + gamma * R * worst, gamma * (1.0 - R)


def td_target(rewards: Tensor, next_values: Tensor, terminated: Tensor, gamma: float,
              R: float, worst: Tensor | float) -> Tensor:
    """The robust TD target ``r + γ(1-R)(1 - term) V(s') + γR m`` (paper Alg. 3 and 5).

    The same number as ``contaminate``'s ``r' + γ' (1 - term) V(s')`` up to the rounding of
    the sum, which is taken in this order (robust TD's, Alg. 5's) so that saved runs
    reproduce bit for bit. ``next_values`` is the bootstrap value at the successor before
    any reset; a terminated step bootstraps its nominal part with 0.
    """
    nxt = torch.where(terminated, torch.zeros_like(next_values), next_values)
    return rewards + gamma * (1.0 - R) * nxt + gamma * R * worst


def td_errors(rewards: Tensor, values: Tensor, next_values: Tensor, terminated: Tensor,
              gamma: float, R: float, worst: Tensor | float) -> Tensor:
    """Robust TD errors ``δ_t = r_t + γR m + γ(1-R)(1 - term_t) V(s'_t) - V(s_t)``.

    ``next_values`` is ``V`` at the successor before any reset (a time-limit end bootstraps
    from its final state); a terminated step bootstraps its nominal part with 0.
    """
    reward, discount = contaminate(rewards, gamma, R, worst)
    return reward + discount * (~terminated).to(values.dtype) * next_values - values


def gae(deltas: Tensor, episode_ends: Tensor, discount: float, lam: float) -> Tensor:
    """GAE(λ) of time-major TD errors (T, B): ``A_t = δ_t + discount λ (1 - end_t) A_{t+1}``.

    ``episode_ends`` (T, B) marks the steps after which a copy starts a new episode
    (terminated, truncated or restarted): the sum stops there. With robust TD errors and
    ``discount = γ(1-R)`` this is robust GAE; at R = 0 it is Schulman et al.'s GAE.
    """
    advantages = torch.zeros_like(deltas)
    running = torch.zeros_like(deltas[0])
    carry = (~episode_ends).to(deltas.dtype) * (discount * lam)
    for t in range(deltas.shape[0] - 1, -1, -1):
        running = deltas[t] + carry[t] * running
        advantages[t] = running
    return advantages


# ------------------------------------------------------------------ V = E_π Q
class ValueInputs(NamedTuple):
    """What ``V(s) = E_{a~π} Q(s, a)`` needs at B states besides the critic."""

    obs: Tensor  # (B, ...) discrete; (K B, ...) continuous: each state's row once per draw
    actions: Tensor  # discrete: π(.|s) (B, A); continuous: K clipped draws a ~ π(.|s) (K, B, d)


def gaussian_inputs(policy: GaussianPolicy, obs: Tensor, generator: torch.Generator,
                    samples: int = VALUE_SAMPLES) -> ValueInputs:
    """``samples`` clipped draws ``a ~ π(.|s)`` per observation and the observations repeated
    to match (draw ``k`` of state ``i`` in row ``k B + i``)."""
    raw = policy.sample_raw(obs, generator, samples)  # (K, B, d)
    rep = obs.unsqueeze(0).expand(samples, *obs.shape).reshape(-1, *obs.shape[1:])
    return ValueInputs(rep, policy.clip(raw))


def expected_q(critic: Critic, inputs: ValueInputs) -> Tensor:
    """``V(s) = Σ_a π(a|s) Q(s,a)`` (discrete), or ``mean_k Q(s, a_k)`` over the draws
    (continuous), (B,)."""
    if not critic.continuous:
        return (inputs.actions * critic.q(inputs.obs)).sum(-1)
    k, b = inputs.actions.shape[0], inputs.actions.shape[1]
    return critic.q_sa(inputs.obs, inputs.actions.reshape(k * b, -1)).view(k, b).mean(0)


def state_values(policy: Policy, critic: Critic, obs: Tensor, generator: torch.Generator,
                 samples: int = VALUE_SAMPLES) -> Tensor:
    """``V(s) = E_{a~π} Q(s, a)`` (B,) at observations ``obs``: exact for discrete actions,
    a mean over ``samples`` clipped Gaussian draws for continuous ones (no gradient)."""
    with torch.no_grad():
        if not policy.continuous:
            return expected_q(critic, ValueInputs(obs, policy.probs(obs)))
        assert isinstance(policy, GaussianPolicy)
        return expected_q(critic, gaussian_inputs(policy, obs, generator, samples))


# ------------------------------------------------------------------ V*: nature's worst value
class WorstValue:
    """The one provider of ``V* = smin_σ`` over nature's choices of ``V(s) = E_π Q(s, ·)``
    (⊥, value 0, among them where the env can terminate; hard min at σ = inf).

    Over which states (``over``): ``"all"`` every state of a tabular env (exact Alg. 3);
    ``"batch"`` the states given (those of the current batch: an over-estimate of the worst
    value); ``"memory"`` the ``candidates`` members of a ``WorstStateMemory`` lowest at its
    last refresh (any env; an optimistic adversary). ``hold`` fixes π for a phase (a TD run)
    and, in memory mode, the candidates and their action draws (``samples`` per state for
    continuous actions); ``__call__`` gives V* for the critic as it is now.
    """

    def __init__(self, critic: Critic, env: BatchedEnv, sigma: float, can_terminate: bool,
                 over: str = "all", memory: WorstStateMemory | None = None,
                 candidates: int = WORST_CANDIDATES, samples: int = TD_VALUE_SAMPLES) -> None:
        if over not in WORST_OVER:
            raise ValueError(f"worst_over must be one of {WORST_OVER}, got {over!r}")
        if over == "memory" and memory is None:
            raise ValueError("worst_over='memory' needs a WorstStateMemory")
        self.critic, self.env, self.over, self.memory = critic, env, over, memory
        self.sigma, self.can_terminate = check_sigma(sigma), bool(can_terminate)
        self.candidates, self.samples = int(candidates), int(samples)
        self.policy: FrozenPolicy | None = None
        self._inputs: ValueInputs | None = None

    def hold(self, policy: FrozenPolicy, generator: torch.Generator) -> None:
        """Fix π (and, in memory mode, the candidates and their draws) for a phase."""
        self.policy = policy
        if self.over != "memory":
            return
        assert self.memory is not None
        states = self.memory.lowest(self.candidates)
        obs = self.env.observe(states)
        if policy.continuous:
            gauss = policy.policy
            assert isinstance(gauss, GaussianPolicy)
            self._inputs = gaussian_inputs(gauss, obs, generator, self.samples)
        else:
            self._inputs = ValueInputs(obs, policy.probs(states))

    def table(self) -> Tensor | None:
        """The critic's (n, A) table where V* is over all states (read once per update and
        shared with the bootstrap), else ``None``."""
        return critic_table(self.critic, self.env) if self.over == "all" else None

    def values(self, states: Tensor | None = None, table: Tensor | None = None) -> Tensor:
        """``V`` of nature's candidate states now (``states``: the batch, batch mode;
        ``table``: the critic's ``table()``, all mode)."""
        policy = self.policy
        assert policy is not None, "hold(policy) first"
        with torch.no_grad():
            if self.over == "all":
                assert policy.table is not None
                Q = critic_table(self.critic, self.env) if table is None else table
                return (policy.table * Q).sum(-1)
            if self.over == "batch":
                assert states is not None, "batch mode needs the batch's states"
                unique = torch.unique(states)
                return (policy.probs(unique) * self.critic.q(self.env.observe(unique))).sum(-1)
            assert self._inputs is not None
            return expected_q(self.critic, self._inputs)

    def __call__(self, states: Tensor | None = None, table: Tensor | None = None) -> Tensor:
        """``V*`` for the critic now (arguments as ``values``)."""
        with torch.no_grad():
            return soft_min(self.values(states, table), self.sigma, self.can_terminate)


def soft_q_target(rewards: Tensor, next_q: Tensor, next_log_prob: Tensor,
                  terminated: Tensor, alpha: Tensor | float, gamma: float, R: float,
                  worst: Tensor | float) -> Tensor:
    """The robust soft-Q target of SAC (docs/method.md §8):
    ``y = r + γR m + γ(1-R)(1 - term)(min_i Q̄_i(s', a') - α log π(a'|s'))``.

    ``next_q`` (members, B) are the target critics at ``(s', a')``, ``a' ~ π(.|s')`` with
    ``next_log_prob`` (B,); ``s'`` is the successor before any reset (a time-limit end
    bootstraps from its final state); ``m`` is nature's worst soft value. At R = 0 this is
    SAC's target (Haarnoja et al. 2018, SB3's ``SAC.train``).
    """
    reward, discount = contaminate(rewards, gamma, R, worst)
    soft = next_q.min(dim=0).values - alpha * next_log_prob
    return reward + discount * (~terminated).to(soft.dtype) * soft
