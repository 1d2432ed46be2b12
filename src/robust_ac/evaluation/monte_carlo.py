"""Monte-Carlo worst-case J on any ``BatchedEnv``: docs/method.md §2's closed form from rollouts.

docs/method.md §5 ("Evaluation without a model"). For a policy π and a state s, nominal rollouts at
the contaminated discount ``c = γ(1-R)`` give

    a(s) = E[Σ_t c^t r_t]          b(s) = γR · E[Σ_t c^t 1{alive at t}]

summed over the steps taken before termination (the step that terminates counts: these are
``mdp.py``'s ``a = M^{-1} r_π`` and ``b = M^{-1} γR 1``, ``M = I - c P_π``). Then
``V(s) = a(s) + b(s) m`` with nature's worst value ``m = min(0 if terminable, min_s a/(1-b))``.
Over a candidate set ``C`` of real states, ``J = E_ρ[a] + E_ρ[b] · m_C``: since ``C ⊂ S`` this
is an *optimistic* estimate (an upper bound of the true worst-case J, up to Monte-Carlo error).

A time limit (``truncated``) does not stop a discounted rollout: the horizon is the discount's,
so a truncated copy continues from ``Transition.final_states``. Rollouts stop after
``T = max_steps`` steps (or, given ``tail > 0``, at the first T with ``c^T <= tail``); each of
``a``, ``b`` then neglects a tail of total weight at most ``c^T / (1 - c)``.

Everything is batched over copies (one Python loop over time steps); copies that terminated
are dropped from the batch. Every function draws all its randomness (actions through ``act``,
the env's ``reset``/``step``, contamination, bootstrap) from its ``generator``: the env's own
generator is swapped for it during the call and restored after, so an evaluation never moves
the training generator and the same seed gives the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from robust_ac.actions import FrozenPolicy
from robust_ac.envs.protocol import BatchedEnv, Transition
from robust_ac.targets import split_discount
from robust_ac.uncertainty import RContamination, worst_choice

Act = Callable[[Tensor], Tensor]  # states (B, ...) -> actions (B, ...)

_BOOTSTRAP_CHUNK = 1 << 20  # elements of one bootstrap gather (8 MiB of indices)


# ---------------------------------------------------------------------------- helpers
@contextmanager
def env_generator(env: BatchedEnv, generator: torch.Generator) -> Iterator[None]:
    """Make ``generator`` the env's source of randomness for the duration of the block."""
    saved = env.generator
    env.generator = generator
    try:
        yield
    finally:
        env.generator = saved


def _rows(mask: Tensor, x: Tensor) -> Tensor:
    """``mask`` (B,) shaped to broadcast over the rows of ``x`` (B, ...)."""
    return mask.reshape(mask.shape + (1,) * (x.dim() - 1))


def _continued(tr: Transition) -> Tensor:
    """Where each copy goes on: ``final_states`` where truncated (a time limit is not
    termination), ``next_states`` elsewhere (meaningless where terminated)."""
    if not bool(tr.truncated.any()):
        return tr.next_states
    return torch.where(_rows(tr.truncated, tr.next_states), tr.final_states, tr.next_states)


def _check(name: str, value: int, low: int = 1) -> int:
    if int(value) < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value}")
    return int(value)


def _discount(env: BatchedEnv, R: float) -> float:
    """The contaminated discount ``γ(1-R)`` (R checked by ``RContamination``)."""
    return split_discount(env.gamma, RContamination(R).R)[1]


def _horizon(c: float, max_steps: int, tail: float) -> int:
    """``max_steps``, or fewer where the discount weight ``c^t`` falls to ``tail`` first."""
    if c <= 0.0:
        return 1
    if tail > 0.0 and c < 1.0:
        return max(1, min(max_steps, math.ceil(math.log(tail) / math.log(c))))
    return max_steps


def _rollout_parts(env: BatchedEnv, act: Act, starts: Tensor, R: float, rollouts: int,
                   max_steps: int, tail: float) -> tuple[Tensor, Tensor, int]:
    """``(a, b, transitions)`` of ``discounted_parts`` (the env's generator already set)."""
    gR, c = split_discount(env.gamma, RContamination(R).R)
    max_steps = _horizon(c, max_steps, tail)
    k = starts.shape[0]
    states = starts.repeat_interleave(rollouts, dim=0)
    n = states.shape[0]
    a = torch.zeros(n, dtype=torch.float64, device=states.device)
    lifetime = torch.full((n,), max_steps, dtype=torch.float64, device=states.device)
    live = torch.arange(n, device=states.device)  # flat index of each row of ``states``
    transitions, weight = 0, 1.0
    for t in range(max_steps):
        if live.numel() == 0:
            break
        tr = env.step(states, act(states))
        transitions += live.numel()
        a.index_add_(0, live, weight * tr.rewards.to(torch.float64))
        weight *= c
        states = _continued(tr)
        if bool(tr.terminated.any()):
            keep = ~tr.terminated
            lifetime[live[tr.terminated]] = t + 1.0  # steps alive, the terminating one included
            states, live = states[keep], live[keep]
    # Σ_{t < L} c^t, L the number of steps alive
    alive_sum = lifetime if c == 1.0 else (1.0 - c ** lifetime) / (1.0 - c)
    return a.reshape(k, rollouts), (gR * alive_sum).reshape(k, rollouts), transitions


def discounted_parts(env: BatchedEnv, act: Act, starts: Tensor, R: float, rollouts: int,
                     max_steps: int, generator: torch.Generator,
                     tail: float = 0.0) -> tuple[Tensor, Tensor]:
    """Per-rollout ``a`` and ``b`` of docs/method.md §5, each of shape (len(starts), rollouts).

    From each start state, ``rollouts`` nominal rollouts (all rows advance as one batch):
    ``a = Σ_t (γ(1-R))^t r_t`` and ``b = γR Σ_t (γ(1-R))^t 1{alive at t}`` over the steps
    taken before termination, the terminating step included, so that ``E[a] + E[b] m`` is
    exactly ``mdp.py``'s ``V = a + b m``. Truncated copies continue from ``final_states``.
    Rollouts stop after ``T = max_steps`` steps, or as soon as ``(γ(1-R))^T <= tail`` where
    ``tail > 0``, neglecting a tail of weight ``(γ(1-R))^T / (1 - γ(1-R))`` in each part.
    """
    _check("rollouts", rollouts)
    _check("max_steps", max_steps)
    with env_generator(env, generator):
        a, b, _ = _rollout_parts(env, act, starts, R, rollouts, max_steps, tail)
    return a, b


def _visited_states(env: BatchedEnv, act: Act, size: int, c: float, max_steps: int,
                    generator: torch.Generator) -> tuple[Tensor, int]:
    """``size`` states ``S_T`` of nominal rollouts from ``s0 ~ ρ``, ``T ~ Geom(1-c)`` on
    {0, 1, ...} capped at ``max_steps - 1``: ``S_T ~ d_ρ``, the visitation of docs/method.md §3 (the
    law of the sampler's B-term states), normalised. A copy that terminates before its ``T``
    goes on from the env's fresh ``s0 ~ ρ`` (so with termination the law is that of the
    restarted chain); a truncated one from ``final_states``. Also the transitions."""
    states = env.reset(size)
    if c <= 0.0:
        return states, 0
    T = torch.empty(size, dtype=torch.float64, device=states.device)
    T = (T.geometric_(1.0 - c, generator=generator) - 1.0).clamp_(max=max_steps - 1).long()
    out = states.clone()
    live = torch.arange(size, device=states.device)
    transitions = 0
    for t in range(int(T.max()) + 1):
        done = T[live] == t
        if bool(done.any()):
            out[live[done]] = states[done]
            states, live = states[~done], live[~done]
        if live.numel() == 0:
            break
        states = _continued(env.step(states, act(states)))
        transitions += live.numel()
    return out, transitions


# ---------------------------------------------------------------------------- worst case
@dataclass
class MCResult:
    """A Monte-Carlo worst-case J (docs/method.md §5) with its bootstrap interval.

    ``m`` is nature's worst value over the candidates (0 where ⊥ is the worst),
    ``worst_state`` the arg-min candidate (a state row of the env) or ``None`` when ⊥ is the
    worst, ``n_candidates`` = |C|, ``transitions`` the env steps simulated (all copies).
    """

    J: float
    ci_low: float
    ci_high: float
    m: float
    n_candidates: int
    worst_state: Tensor | None
    transitions: int


def _replicates(a0: Tensor, b0: Tensor, a_c: Tensor, b_c: Tensor, replicates: int,
                generator: torch.Generator) -> tuple[Tensor, Tensor, Tensor]:
    """Bootstrap replicates of ``E_ρ[a]`` (B,), ``E_ρ[b]`` (B,) and of every candidate's
    ratio ``mean a / (1 - mean b)`` (B, |C|).

    The start rows are i.i.d. (``s0 ~ ρ``) and resampled as units (their rollout means), so the
    spread of ``ρ`` is covered; within each candidate row (a fixed state) the rollouts are
    resampled. ``a0``, ``b0``: (starts, rollouts); ``a_c``, ``b_c``: (|C|, rollouts).
    """
    k, dev = a0.shape[0], a0.device
    pick = torch.randint(k, (replicates, k), generator=generator, device=dev)
    Ea, Eb = a0.mean(1)[pick].mean(1), b0.mean(1)[pick].mean(1)
    n_c, r = a_c.shape
    ratio = torch.empty(replicates, n_c, dtype=torch.float64, device=dev)
    chunk = max(1, _BOOTSTRAP_CHUNK // max(1, n_c * r))
    for lo in range(0, replicates if n_c else 0, chunk):
        size = min(chunk, replicates - lo)
        idx = torch.randint(r, (size, n_c, r), generator=generator, device=dev)
        ma = a_c.expand(size, n_c, r).gather(2, idx).mean(2)
        mb = b_c.expand(size, n_c, r).gather(2, idx).mean(2)
        ratio[lo:lo + size] = ma / (1.0 - mb)
    # the bootstrap variance of a mean of n values is (n-1)/n of the unbiased one: rescale
    Ea0, Eb0 = a0.mean(), b0.mean()
    inflate = math.sqrt(k / (k - 1)) if k > 1 else 1.0
    Ea, Eb = Ea0 + inflate * (Ea - Ea0), Eb0 + inflate * (Eb - Eb0)
    if r > 1:
        ratio0 = a_c.mean(1) / (1.0 - b_c.mean(1))
        ratio = ratio0 + math.sqrt(r / (r - 1)) * (ratio - ratio0)
    return Ea, Eb, ratio


def _interval(J_c: Tensor, boot: Tensor, level: float) -> tuple[float, float]:
    """Confidence bounds at ``level`` for ``J = min_i J_i`` from estimates ``J_c`` (k,) and
    their bootstrap replicates ``boot`` (B, k) (inference on a minimum, "intersection bounds").

    The percentile interval of ``min_i`` is wrong here: with many near-tied candidates the
    min of noisy estimates is biased down and its replicates twice as much. Instead, with
    ``α = (1 - level) / 2`` and ``t = (boot - J_c) / se``: the lower bound is
    ``min_i (J_i - q_i)``, ``q_i`` the pointwise (1-α)-quantile of ``boot_i - J_i`` (it fails
    only if the true arg-min's own bound fails); the upper bound is ``min_i (J_i + q se_i)``
    over the plausible minimisers ``V`` (candidates whose simultaneous lower bound, at level
    ``1 - 0.1/log k``, lies below the smallest upper bound), ``q`` the (1-α)-quantile of
    ``max_{i∈V} -t_i`` (a simultaneous bound over V). Each side misses with probability at
    most about α, about α where one candidate is clearly the minimum, less with near ties.
    """
    alpha = (1.0 - level) / 2.0
    dev = boot - J_c
    se = dev.std(0).clamp(min=1e-300)
    low = (J_c - torch.quantile(dev, 1.0 - alpha, dim=0)).min()
    t = dev / se
    sel = 1.0 - 0.1 / math.log(max(J_c.shape[0], 3))
    q_sel = torch.quantile(t.abs().amax(1), sel)
    plausible = J_c - q_sel * se <= (J_c + q_sel * se).min()
    q = torch.quantile((-t[:, plausible]).amax(1), 1.0 - alpha).clamp(min=0.0)
    high = (J_c + q * se)[plausible].min()
    return float(low), float(high)


def mc_worst_case(env: BatchedEnv, act: Act, R: float, *, starts: int, rollouts: int,
                  candidates: Tensor | None, sampled_candidates: int, max_steps: int,
                  level: float, generator: torch.Generator, bootstrap: int = 1000,
                  tail: float = 0.0) -> MCResult:
    """The Monte-Carlo worst-case J of docs/method.md §5, with a bootstrap interval at ``level``.

    ``starts`` initial states ``s0 ~ ρ`` (``env.reset``) and the candidate set ``C`` = the
    given ``candidates`` (e.g. the worst-state memory) plus ``sampled_candidates`` states
    ``S_T ~ d_ρ`` (``T ~ Geom(1-γ(1-R))`` steps of a nominal rollout from ``s0 ~ ρ``, capped
    at the horizon: real reachable states) each get ``rollouts`` nominal rollouts (see
    ``discounted_parts``, ``tail`` included), all in one batch. Then ``m = min(0 if
    env.can_terminate, min_{s∈C} mean a(s) / (1 - mean b(s)))`` and ``J = mean_ρ a + mean_ρ b
    · m``.

    This is an **optimistic** estimate: ``C ⊂ S``, so J is an upper bound of the true
    worst-case J up to Monte-Carlo error (with C = S, its only bias is the min's: the min of
    noisy per-candidate estimates is biased *down*, by up to a few standard errors where many
    candidates are near the minimum; more rollouts shrink it).

    The interval comes from ``bootstrap`` replicates (``_replicates``: start rows resampled
    as units, rollouts resampled within each candidate row, m and J recomputed), read as
    inference on a minimum (``_interval``), not as percentiles (which miss the truth on Taxi
    with C = S: the replicates' min is biased down twice). Its coverage is at least ``level``
    (about ``level`` where one candidate is clearly the worst, more where several are close),
    given ``rollouts`` >= 16 or so: with fewer, the within-row bootstrap of skewed returns is
    too crude and the upper bound misses more often. With an empty C and no termination there
    is no worst value: a ``ValueError``.
    """
    _check("starts", starts)
    _check("rollouts", rollouts)
    _check("max_steps", max_steps)
    _check("sampled_candidates", sampled_candidates, 0)
    _check("bootstrap", bootstrap)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    c = _discount(env, R)
    with env_generator(env, generator):
        s0 = env.reset(starts)
        pool = [] if candidates is None else [candidates.to(s0.device)]
        walk = 0
        if sampled_candidates:
            visited, walk = _visited_states(env, act, sampled_candidates, c,
                                            _horizon(c, max_steps, tail), generator)
            pool.append(visited)
        C = torch.cat(pool) if pool else s0[:0]
        if C.shape[0] == 0 and not env.can_terminate:
            raise ValueError("no candidate states and the env cannot terminate: the worst "
                             "value is undefined (give candidates or sampled_candidates > 0)")
        a, b, steps = _rollout_parts(env, act, torch.cat([s0, C]), R, rollouts, max_steps,
                                     tail)
        a0, b0, a_c, b_c = a[:starts], b[:starts], a[starts:], b[starts:]
        ratio = a_c.mean(1) / (1.0 - b_c.mean(1))
        m, arg = worst_choice(ratio, env.can_terminate)  # ⊥ wins where every candidate is > 0
        Ea, Eb = a0.mean(), b0.mean()
        J = Ea + Eb * m
        Ea_s, Eb_s, ratio_s = _replicates(a0, b0, a_c, b_c, bootstrap, generator)
    # J = min over nature's choices i of J_i = E_ρ a + E_ρ b · ratio_i (⊥: ratio 0)
    J_c = Ea + Eb * ratio
    boot = Ea_s[:, None] + Eb_s[:, None] * ratio_s
    if env.can_terminate:
        J_c, boot = torch.cat([J_c, Ea[None]]), torch.cat([boot, Ea_s[:, None]], dim=1)
    low, high = _interval(J_c, boot, level)
    worst = None if arg is None else C[arg].clone()
    return MCResult(float(J), low, high, float(m), int(C.shape[0]), worst, walk + steps)


def visited_states(env: BatchedEnv, act: Act, size: int, R: float, max_steps: int,
                   generator: torch.Generator, tail: float = 0.0) -> Tensor:
    """``size`` states ``S_T ~ d_ρ`` of π (``T ~ Geom(1-γ(1-R))`` steps of a nominal rollout
    from ``s0 ~ ρ``, capped at the horizon): the candidates ``mc_worst_case`` samples."""
    _check("size", size)
    _check("max_steps", max_steps)
    c = _discount(env, R)
    with env_generator(env, generator):
        states, _ = _visited_states(env, act, size, c, _horizon(c, max_steps, tail), generator)
    return states


def common_worst_case(env: BatchedEnv, make_acts: Sequence[Callable[[torch.Generator], Act]],
                      R: float, *, starts: int, rollouts: int, sampled_candidates: int,
                      max_steps: int, level: float, seed: int, bootstrap: int = 1000,
                      tail: float = 0.0) -> list[MCResult]:
    """``mc_worst_case`` of each policy against ONE candidate set: the pool of
    ``sampled_candidates`` visited states of every policy (``visited_states``). A policy is
    ``make_act(generator)``: its actions, drawing any randomness from ``generator``.

    Each policy's own candidates are its own visits, so two policies scored separately face
    different natures: one that never visits a bad region is not offered it, and its J is the
    more optimistic. The pool offers every policy the states any of them reaches (its own
    visits among them), so the Js, each still an upper bound of the true worst-case J,
    compare policies on the same nature. Every policy gets the same ``seed``: the same start
    states (common random numbers).
    """
    _check("sampled_candidates", sampled_candidates)
    if not make_acts:
        raise ValueError("make_acts must hold at least one policy")

    def generator(offset: int) -> torch.Generator:
        return torch.Generator(env.device).manual_seed(int(seed) + offset)

    pool = []
    for i, make_act in enumerate(make_acts):
        gen = generator(1 + i)
        pool.append(visited_states(env, make_act(gen), sampled_candidates, R, max_steps, gen,
                                   tail))
    candidates = torch.cat(pool)
    out = []
    for make_act in make_acts:
        gen = generator(0)
        out.append(mc_worst_case(env, make_act(gen), R, starts=starts, rollouts=rollouts,
                                 candidates=candidates, sampled_candidates=0,
                                 max_steps=max_steps, level=level, generator=gen,
                                 bootstrap=bootstrap, tail=tail))
    return out


# ---------------------------------------------------------------------------- checks
def contaminated_value(env: BatchedEnv, act: Act, R: float, worst_state: Tensor | None,
                       episodes: int, max_steps: int, generator: torch.Generator,
                       tail: float = 0.0) -> tuple[float, float]:
    """Mean and standard error of the discounted return (at γ) of the contaminated process.

    docs/method.md §5's assumption-free check: from ``s0 ~ ρ``, each step, with probability R the
    next state is ``worst_state`` (or, when it is ``None``, i.e. ⊥ is the worst, the episode
    ends with value 0), else the nominal successor (a nominal termination ends the episode
    unless the jump happens; a truncated copy continues from ``final_states``). Episodes
    stop after ``T = max_steps`` steps or once ``γ^T <= tail`` (``tail > 0``), neglecting a
    tail of weight ``γ^T / (1-γ)``.
    """
    _check("episodes", episodes, 2)
    _check("max_steps", max_steps)
    R = RContamination(R).R
    with env_generator(env, generator):
        states = env.reset(episodes)
        ret = torch.zeros(episodes, dtype=torch.float64, device=states.device)
        live = torch.arange(episodes, device=states.device)
        w = None if worst_state is None else worst_state.to(states.device, states.dtype)
        weight = 1.0
        for _ in range(_horizon(env.gamma, max_steps, tail)):
            if live.numel() == 0:
                break
            tr = env.step(states, act(states))
            ret.index_add_(0, live, weight * tr.rewards.to(torch.float64))
            weight *= env.gamma
            jump = torch.rand(live.numel(), generator=generator, device=states.device,
                              dtype=torch.float64) < R
            states = _continued(tr)
            if w is None:
                keep = ~(tr.terminated | jump)
            else:
                keep = ~tr.terminated | jump
                states = torch.where(_rows(jump, states), w, states)
            if not bool(keep.all()):
                states, live = states[keep], live[keep]
    return float(ret.mean()), float(ret.std() / math.sqrt(episodes))


def nominal_returns(env: BatchedEnv, act: Act, episodes: int, max_steps: int,
                    generator: torch.Generator) -> Tensor:
    """The undiscounted return (episodes,) of one nominal episode per copy from ``s0 ~ ρ``,
    each ending at its first terminated or truncated step or after ``max_steps`` steps
    (the number gymnasium users know; docs/method.md §5)."""
    _check("episodes", episodes)
    _check("max_steps", max_steps)
    with env_generator(env, generator):
        states = env.reset(episodes)
        ret = torch.zeros(episodes, dtype=torch.float64, device=states.device)
        live = torch.arange(episodes, device=states.device)
        for _ in range(max_steps):
            if live.numel() == 0:
                break
            tr = env.step(states, act(states))
            ret.index_add_(0, live, tr.rewards.to(torch.float64))
            keep = ~(tr.terminated | tr.truncated)
            states, live = tr.next_states[keep], live[keep]
    return ret


# ---------------------------------------------------------------------------- evaluator
class MonteCarloEvaluator:
    """Scores policies of any ``BatchedEnv`` by Monte Carlo (docs/method.md §5), for logging.

    ``__call__`` gives the optimistic worst-case J at radius R with its bootstrap interval
    at ``level`` (``mc_worst_case`` over ``starts`` start states and a candidate set of the
    given memory plus ``candidates`` sampled visited states, ``rollouts`` each) and the
    undiscounted nominal episode return of the stochastic and of the greedy (arg-max) policy
    over ``episodes`` episodes. Its own generator (from ``seed``) drives everything, so an
    evaluation never disturbs training randomness; the env's generator is restored after.
    ``max_steps`` caps every rollout and episode; ``tail > 0`` also stops the discounted
    rollouts once ``(γ(1-R))^t <= tail`` (e.g. 1e-6: about 130 steps at γ(1-R) = 0.9 instead of
    ``max_steps``; the nominal episodes still run to their end or ``max_steps``).
    """

    def __init__(self, env: BatchedEnv, R: float, episodes: int, rollouts: int, starts: int,
                 candidates: int, max_steps: int, level: float, seed: int,
                 tail: float = 0.0) -> None:
        self.env, self.R = env, RContamination(R).R
        self.episodes = _check("episodes", episodes, 2)
        self.rollouts = _check("rollouts", rollouts)
        self.starts = _check("starts", starts)
        self.candidates = _check("candidates", candidates, 0)
        self.max_steps = _check("max_steps", max_steps)
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must lie in (0, 1), got {level}")
        self.level = float(level)
        if not 0.0 <= tail < 1.0:
            raise ValueError(f"tail must lie in [0, 1), got {tail}")
        self.tail = float(tail)
        self.generator = torch.Generator(env.device).manual_seed(int(seed))
        self.last: MCResult | None = None

    def __call__(self, policy: nn.Module,
                 memory_states: Tensor | None = None) -> dict[str, float]:
        """Metrics of ``policy`` (a ``robust_ac.policies`` module), keyed by TensorBoard tag;
        ``memory_states`` (e.g. the worst-state memory) join the candidate set."""
        frozen = FrozenPolicy(policy, self.env)  # type: ignore[arg-type]
        gen = self.generator

        def act(states: Tensor) -> Tensor:
            return frozen.sample(states, gen)

        def greedy(states: Tensor) -> Tensor:
            return frozen.greedy(states)

        res = mc_worst_case(self.env, act, self.R, starts=self.starts, rollouts=self.rollouts,
                            candidates=memory_states, sampled_candidates=self.candidates,
                            max_steps=self.max_steps, level=self.level, generator=gen,
                            tail=self.tail)
        self.last = res
        ret = nominal_returns(self.env, act, self.episodes, self.max_steps, gen)
        det = nominal_returns(self.env, greedy, self.episodes, self.max_steps, gen)
        return {"robust/worst_case_J": res.J, "robust/worst_case_J_low": res.ci_low,
                "robust/worst_case_J_high": res.ci_high,
                "robust/mc_candidates": float(res.n_candidates),
                "robust/mc_worst_value": res.m,
                "eval/nominal_return_mean": float(ret.mean()),
                "eval/nominal_return_std": float(ret.std()),
                "eval/greedy_return_mean": float(det.mean()),
                "eval/greedy_return_std": float(det.std()),
                "eval/episodes": float(self.episodes)}
