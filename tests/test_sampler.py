"""The geometric-horizon sampler (Alg. 4/6): S_T ~ d_s exactly, and g is unbiased for ∇J.

Unbiasedness is checked against the exact oracle ``robust_gradient_table`` (Theorem 3.2 /
5.1, with the termination-exact κ) contracted with the policy's Jacobian; each check also
shows that a plausible mistake (the paper's κ with termination, the D term without the
weights' mass) is rejected by the same statistics.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch
from conftest import chi_square, random_mdp, random_policy

from robust_ac.actions import FrozenPolicy, cdf_table, normalized_advantage, sample_actions
from robust_ac.envs import BatchedSimulator, make_tabular
from robust_ac.envs.classic import BatchedCartPole, BatchedPendulum
from robust_ac.gradients import (
    robust_gradient_table,
    robust_policy_gradient,
)
from robust_ac.mdp import TabularMDP, evaluate_policy, robust_q, robust_value, visitation
from robust_ac.policies import DirectPolicy, MLPPolicy, SoftmaxPolicy, make_policy
from robust_ac.sampler import (
    GradientSample,
    geometric_horizons,
    rollout,
    sample_robust_gradient,
    vine_q,
    vine_rollouts,
)
from robust_ac.surrogates import mirror_target
from robust_ac.uncertainty import min_weights

torch.set_num_threads(1)


def direct(pi: torch.Tensor) -> DirectPolicy:
    policy = DirectPolicy(*pi.shape)
    with torch.no_grad():
        policy.theta.copy_(pi)
    return policy


def draws(policy: torch.nn.Module, mdp: TabularMDP, R: float, sigma: float, pairs: int,
          repeats: int, seed: int = 0, **kw: object) -> list[GradientSample]:
    """``repeats`` independent estimates from the exact robust Q (or Q_σ) of ``policy``."""
    gen = torch.Generator().manual_seed(seed)
    sim = BatchedSimulator(mdp, gen)
    with torch.no_grad():
        Q = robust_q(mdp, policy.matrix().detach(), R, sigma)
    return [sample_robust_gradient(policy, Q, sim, mdp.gamma, R, sigma, pairs, gen, **kw)
            for _ in range(repeats)]


def z_scores(samples: torch.Tensor, exact: torch.Tensor) -> torch.Tensor:
    """Per-coordinate ``(mean - exact) / standard error`` over the first dimension."""
    mean = samples.mean(0)
    se = samples.std(0) / math.sqrt(samples.shape[0])
    return (mean - exact) / se.clamp(min=1e-12)


def flat(grads: list[torch.Tensor]) -> torch.Tensor:
    return torch.cat([g.reshape(-1) for g in grads])


# --------------------------------------------------------------------------- horizons, S_T


def test_geometric_horizon_pmf() -> None:
    p, size = 0.3, 200_000
    T = geometric_horizons(size, p, torch.Generator().manual_seed(1)).numpy()
    K = 25
    counts = np.bincount(np.minimum(T, K), minlength=K + 1)
    pmf = p * (1 - p) ** np.arange(K + 1)
    pmf[K] = (1 - p) ** K  # P(T >= K)
    stat, crit = chi_square(counts, pmf)
    assert stat < crit
    assert (T >= 0).all()
    assert geometric_horizons(10, 1.0, torch.Generator()).eq(0).all()
    with pytest.raises(ValueError, match="geometric"):
        geometric_horizons(3, 0.0, torch.Generator())


def test_action_sampling_matches_policy() -> None:
    pi = random_policy(4, 5, seed=3)
    pi[1] = torch.tensor([0.0, 0.5, 0.0, 0.5, 0.0], dtype=torch.float64)  # zero-prob actions
    states = torch.arange(4).repeat_interleave(50_000)
    a = sample_actions(cdf_table(pi), states, torch.Generator().manual_seed(0))
    counts = np.zeros((4, 5))
    np.add.at(counts, (states.numpy(), a.numpy()), 1)
    stat, crit = chi_square(counts, pi.numpy())
    assert stat < crit


@pytest.mark.parametrize("terminate", [False, True])
def test_end_state_is_distributed_as_visitation(terminate: bool) -> None:
    """From a fixed start, S_T ~ d_s (plus a 'terminated before T' cell of mass 1 - |d_s|)."""
    mdp = random_mdp(n=7, A=3, terminate=terminate, seed=4)
    pi, R, start, size = random_policy(7, 3, seed=1), 0.2, 2, 300_000

    def end_counts(p_geom: float) -> np.ndarray:
        gen = torch.Generator().manual_seed(5)
        sim = BatchedSimulator(mdp, gen)
        T = geometric_horizons(size, p_geom, gen)
        frozen = FrozenPolicy(None, sim, table=pi)
        end, alive, _ = rollout(sim, frozen, torch.full((size,), start), T, gen)
        counts = np.bincount(end[alive].numpy(), minlength=7).astype(float)
        return np.append(counts, float((~alive).sum()))

    d = visitation(mdp, pi, R, torch.eye(7, dtype=torch.float64)[start]).numpy()
    probs = np.append(d, 1.0 - d.sum())
    if not terminate:
        assert abs(probs[-1]) < 1e-12
        probs[-1] = 0.0
    c = 1 - mdp.gamma + mdp.gamma * R
    stat, crit = chi_square(end_counts(c), probs)
    assert stat < crit
    # the test can fail: the un-contaminated horizon Geom(1-γ) gives another distribution
    stat_wrong, _ = chi_square(end_counts(1 - mdp.gamma), probs)
    assert stat_wrong > 10 * crit


# --------------------------------------------------------------------------- unbiasedness


@pytest.mark.parametrize("sigma", [math.inf, 2.0], ids=["hard", "smoothed"])
def test_unbiased_direct_no_termination(sigma: float) -> None:
    """Thm 3.2 (hard) / Thm 5.1 (smoothed): E[g] = ∇J for the direct class, κ = γR/(1-γ)."""
    mdp = make_tabular("garnet", n_states=8, n_actions=3, seed=2, reward="random")
    pi, R = random_policy(8, 3, seed=2), 0.25
    samples = draws(direct(pi), mdp, R, sigma, pairs=20_000, repeats=30)
    assert all(abs(s.kappa - mdp.gamma * R / (1 - mdp.gamma)) < 1e-12 for s in samples)
    assert all(s.alive_rho == 1.0 and s.alive_worst == 1.0 for s in samples)
    g = torch.stack([s.grads[0] for s in samples])
    exact = robust_gradient_table(mdp, pi, R, sigma)
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.02 * exact.norm()
    # the D term matters: B alone is far off
    b_only = torch.stack([s.B[0] for s in samples])
    assert z_scores(b_only, exact).abs().max() > 20


@pytest.mark.parametrize("kind", ["softmax", "mlp"])
def test_unbiased_parametric_policy(kind: str) -> None:
    """For softmax and MLP policies, E[g] = Σ ∂J/∂π ∇_θ π (the oracle through the Jacobian)."""
    mdp = make_tabular("garnet", n_states=6, n_actions=3, seed=3, reward="random")
    torch.manual_seed(0)
    policy = SoftmaxPolicy(6, 3) if kind == "softmax" else MLPPolicy(6, 3, hidden=(5,))
    if kind == "softmax":
        with torch.no_grad():
            policy.logits.normal_()
    R, sigma = 0.2, 3.0
    samples = draws(policy, mdp, R, sigma, pairs=20_000, repeats=30)
    g = torch.stack([flat(s.grads) for s in samples])
    exact = flat(robust_policy_gradient(mdp, policy, R, sigma))
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.03 * exact.norm()


def terminating_mdp(shift: float) -> TabularMDP:
    """A random MDP where half the rows terminate with 0-50 % probability, rewards shifted."""
    base = random_mdp(n=8, A=3, terminate=True, seed=7)
    return TabularMDP(base.P, base.r + shift, base.gamma, base.rho)


@pytest.mark.parametrize(("shift", "sigma"), [(-0.8, math.inf), (0.8, 2.0)],
                         ids=["hard", "smoothed-partial-mass"])
def test_unbiased_with_termination(shift: float, sigma: float) -> None:
    """With termination, κ = γR|d_ρ|/(c - γR|d_w|) (alive fractions) and the D term weighted by
    the soft-min mass |w| < 1 give E[g] = ∇J; the paper's constant κ does not."""
    mdp = terminating_mdp(shift)
    pi, R = random_policy(8, 3, seed=4), 0.3
    V = robust_value(mdp, pi, R, sigma)
    mass = float(min_weights(V, sigma, True).sum())
    if math.isinf(sigma):
        assert (V < 0).all() and mass == 1.0  # a real state is the worst
    else:
        assert 0.3 < mass < 0.6  # the terminal outcome (value 0) carries real soft weight
    samples = draws(direct(pi), mdp, R, sigma, pairs=20_000, repeats=30)
    assert all(abs(s.mass_worst - mass) < 1e-12 for s in samples)
    assert np.mean([s.alive_rho for s in samples]) < 0.95  # termination is frequent
    g = torch.stack([s.grads[0] for s in samples])
    exact = robust_gradient_table(mdp, pi, R, sigma)
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.02 * exact.norm()
    # plausible mistakes are rejected by the same statistic
    kappa_paper = mdp.gamma * R / (1 - mdp.gamma)
    paper = torch.stack([s.B[0] + kappa_paper * s.D[0] for s in samples])
    assert z_scores(paper, exact).abs().max() > 20
    if not math.isinf(sigma):
        no_mass = torch.stack([s.B[0] + s.kappa * s.D[0] / mass for s in samples])
        assert z_scores(no_mass, exact).abs().max() > 10


def test_terminal_outcome_worst_drops_the_d_term() -> None:
    """Hard min, positive values, termination: nature's worst is ⊥ (value 0): w = 0, g = B."""
    mdp = terminating_mdp(shift=1.5)
    pi, R = random_policy(8, 3, seed=5), 0.3
    assert (robust_value(mdp, pi, R) > 0).all()
    samples = draws(direct(pi), mdp, R, math.inf, pairs=20_000, repeats=20)
    assert all(s.mass_worst == 0.0 and s.kappa == 0.0 for s in samples)
    assert all(float(s.D[0].abs().max()) == 0.0 for s in samples)
    g = torch.stack([s.grads[0] for s in samples])
    assert torch.equal(g, torch.stack([s.B[0] for s in samples]))
    exact = robust_gradient_table(mdp, pi, R)
    assert z_scores(g, exact).abs().max() < 4.5


def test_frozenlake_unbiased() -> None:
    """FrozenLake (holes and goal terminate, rewards >= 0): hard min, E[g] = ∇J."""
    mdp = make_tabular("FrozenLake-v1")
    pi, R = random_policy(16, 4, seed=6), 0.2
    samples = draws(direct(pi), mdp, R, math.inf, pairs=20_000, repeats=30)
    g = torch.stack([s.grads[0] for s in samples])
    exact = robust_gradient_table(mdp, pi, R)
    live = exact.abs() > 0  # states never visited have an exactly-zero gradient
    assert torch.equal(g.abs().amax(0) > 0, live)
    assert z_scores(g, exact)[live].abs().max() < 4.5


def test_zero_radius_is_the_vanilla_actor_critic_gradient() -> None:
    """R = 0: no D trajectories, B = (1/(1-γ)) Σ d_ρ ∇π Q, the vanilla policy gradient."""
    mdp = make_tabular("garnet", n_states=8, n_actions=3, seed=2, reward="random")
    pi = random_policy(8, 3, seed=8)
    samples = draws(direct(pi), mdp, 0.0, math.inf, pairs=20_000, repeats=30)
    assert all(s.kappa == 0.0 and s.mass_worst == 0.0 for s in samples)
    g = torch.stack([s.grads[0] for s in samples])
    # the vanilla theorem, written out: d_ρ with discount γ and the nominal Q
    d = visitation(mdp, pi, 0.0, mdp.rho)
    Q = robust_q(mdp, pi, 0.0)
    vanilla = d[:, None] * Q / (1 - mdp.gamma)
    assert torch.allclose(vanilla, robust_gradient_table(mdp, pi, 0.0))
    assert z_scores(g, vanilla).abs().max() < 4.5


def test_optimisation_measure() -> None:
    """``measure`` draws s_0 ~ μ: E[g] = ∇J_μ (the oracle with ``measure=μ``)."""
    mdp = terminating_mdp(shift=-0.8)
    pi, R = random_policy(8, 3, seed=9), 0.3
    mu = torch.full((8,), 1 / 8, dtype=torch.float64)
    samples = draws(direct(pi), mdp, R, math.inf, pairs=20_000, repeats=30, measure=mu)
    g = torch.stack([s.grads[0] for s in samples])
    exact = robust_gradient_table(mdp, pi, R, measure=mu)
    assert z_scores(g, exact).abs().max() < 4.5
    assert (exact - robust_gradient_table(mdp, pi, R)).abs().max() > 0.1  # μ ≠ ρ matters


def _softmax_on_a_garnet() -> tuple[TabularMDP, SoftmaxPolicy, float]:
    """A random-reward G(8,3), a tabular softmax policy with N(0,1) logits, R = 0.25."""
    mdp = make_tabular("garnet", n_states=8, n_actions=3, seed=2, reward="random")
    torch.manual_seed(0)
    policy = SoftmaxPolicy(8, 3)
    with torch.no_grad():
        policy.logits.normal_()
    return mdp, policy, 0.25


def test_natural_step_is_the_centred_exact_gradient_in_logit_space() -> None:
    """``natural=True`` on a tabular softmax policy: E[g] with respect to the logits is
    ``ν(s) (Q(s,a) - mean_a Q(s,a))`` (softmax NPG), i.e. the exact gradient of the direct
    class ``∂J/∂π(a|s) = ν(s) Q(s,a)`` centred over actions (B and D terms, κ included)."""
    mdp, policy, R = _softmax_on_a_garnet()
    pi = policy.matrix().detach()
    samples = draws(policy, mdp, R, math.inf, pairs=20_000, repeats=30, natural=True)
    g = torch.stack([s.grads[0] for s in samples])
    G = robust_gradient_table(mdp, pi, R, math.inf)
    exact = G - G.mean(-1, keepdim=True)
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.02 * exact.norm()
    # it is not the plain gradient (which is π-weighted)
    plain = flat(robust_policy_gradient(mdp, policy, R, math.inf)).view(8, 3)
    assert (plain - exact).norm() > 0.2 * exact.norm()


def test_mirror_target_is_rpgs_scale_free_step() -> None:
    """``mirror_target``: π ∝ π_t exp(η Â) with rpg's normalized advantage, the same for Q
    scaled by any c > 0, and π_t itself where π_t is already greedy."""
    torch.manual_seed(0)
    probs = torch.softmax(torch.randn(5, 4, dtype=torch.float64), -1)
    q = torch.randn(5, 4, dtype=torch.float64)
    target = mirror_target(probs, q, 1.0)
    expected = torch.softmax(probs.log() + normalized_advantage(q, probs), -1)
    assert torch.allclose(target, expected, atol=1e-14, rtol=0)
    assert torch.allclose(mirror_target(probs, 37.0 * q, 1.0), target, atol=1e-13, rtol=0)
    V = (probs * q).sum(-1)
    assert bool(((target * q).sum(-1) > V).all())  # every state improves
    greedy = torch.nn.functional.one_hot(q.argmax(-1), 4).to(torch.float64)
    assert torch.allclose(mirror_target(greedy, q, 1.0), greedy, atol=1e-12, rtol=0)


def test_mirror_mix_starts_the_step_from_the_fixed_share_policy() -> None:
    """``mirror_target(..., mix=ε)``: ``π' ∝ ((1-ε) π_t + ε/A) exp(η Â)`` with ``Â`` of π_t
    itself; a state deterministic on its worst action keeps target mass ``>= ε e^η / (A Z)``
    on the best one (the cross-entropy fit's pull there is that, not ~0)."""
    torch.manual_seed(1)
    probs = torch.softmax(torch.randn(5, 4, dtype=torch.float64), -1)
    q = torch.randn(5, 4, dtype=torch.float64)
    eps = 1e-3
    expected = torch.softmax(torch.log((1 - eps) * probs + eps / 4)
                             + normalized_advantage(q, probs), -1)
    assert torch.allclose(mirror_target(probs, q, 1.0, eps), expected, atol=1e-14, rtol=0)
    stuck = torch.nn.functional.one_hot(q.argmin(-1), 4).to(torch.float64)
    best = q.argmax(-1, keepdim=True)
    assert float(mirror_target(stuck, q, 1.0).gather(-1, best).max()) < 1e-100
    assert float(mirror_target(stuck, q, 1.0, eps).gather(-1, best).min()) > eps / 4


def test_mirror_step_in_expectation_is_the_weighted_move_to_the_target() -> None:
    """``mirror=η`` on a tabular softmax policy: E[g] with respect to the logits is
    ``ν(s) (π'(·|s) - π_t(·|s))``, the cross-entropy's gradient towards the mirror target
    π' weighted by the exact gradient's state weights ``ν(s) = ∂J/∂π(a|s) / Q(s,a)``
    (B and D terms, κ included)."""
    mdp, policy, R = _softmax_on_a_garnet()
    pi = policy.matrix().detach().to(torch.float64)
    samples = draws(policy, mdp, R, math.inf, pairs=20_000, repeats=30, mirror=1.0)
    g = torch.stack([s.grads[0] for s in samples]).to(torch.float64)
    Q = robust_q(mdp, pi, R)
    nu = (robust_gradient_table(mdp, pi, R, math.inf) / Q)[:, :1]  # the same in every column
    exact = nu * (mirror_target(pi, Q, 1.0) - pi)
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.02 * exact.norm()


def test_mirror_logits_fit_in_expectation_is_the_weighted_advantage_step() -> None:
    """``mirror_fit="logits"`` on a tabular softmax policy: E[g] with respect to the logits is
    ``ν(s) c(η Â(s,·))`` (``c``: centring over the actions), the least-squares residual of
    the logits towards the mirror target's, at every action: it does not vanish where
    π(a|s) does, unlike the cross-entropy's ``π' - π``."""
    mdp, policy, R = _softmax_on_a_garnet()
    with torch.no_grad():  # one state nearly deterministic on its worst action
        pi0 = policy.matrix().detach()
        worst = int(robust_q(mdp, pi0, R)[0].argmin())
        policy.logits[0] = torch.full_like(policy.logits[0], -8.0)
        policy.logits[0, worst] = 8.0
    pi = policy.matrix().detach().to(torch.float64)
    samples = draws(policy, mdp, R, math.inf, pairs=20_000, repeats=30, mirror=1.0,
                    mirror_fit="logits")
    g = torch.stack([s.grads[0] for s in samples]).to(torch.float64)
    Q = robust_q(mdp, pi, R)
    nu = (robust_gradient_table(mdp, pi, R, math.inf) / Q)[:, :1]
    A = normalized_advantage(Q, pi)
    exact = nu * (A - A.mean(-1, keepdim=True))
    assert z_scores(g, exact).abs().max() < 4.5
    assert (g.mean(0) - exact).norm() < 0.02 * exact.norm()
    with pytest.raises(ValueError, match="mirror_fit"):
        draws(policy, mdp, R, math.inf, pairs=10, repeats=1, mirror=1.0, mirror_fit="logit")
    # the stuck state moves towards its best action by O(ν); the cross-entropy barely does
    ce = nu * (mirror_target(pi, Q, 1.0) - pi)
    best = int(Q[0].argmax())
    assert float(exact[0, best]) > 1e4 * abs(float(ce[0, best])) > 0


def test_mirror_logits_fit_floors_the_target_at_log_1e_minus_9() -> None:
    """The target's log-probabilities are floored at ``log 1e-9``: a policy already at the
    floor on a greedy state has zero residual (the logits stop growing)."""
    from robust_ac.surrogates import MIRROR_FLOOR, logit_residual

    floor = MIRROR_FLOOR
    assert floor == 1e-9
    at_floor = torch.tensor([[1.0 - 2 * floor, floor, floor]], dtype=torch.float64)
    further = torch.tensor([[1.0 - 2e-12, 1e-12, 1e-12]], dtype=torch.float64)
    assert float(logit_residual(at_floor, further).abs().max()) < 1e-6
    assert float(logit_residual(further, further).abs().max()) > 4.0  # pulled back up


def test_stable_ranking_needs_the_greedy_gain_above_twice_the_critics_last_change() -> None:
    """``stable_ranking``: gain ``max_a Q - Σ π Q`` against ``2 max_a |Q - Q_prev|``."""
    from robust_ac.surrogates import stable_ranking

    q = torch.tensor([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]], dtype=torch.float64)
    probs = torch.tensor([[0.0, 1.0], [0.0, 1.0], [1.0, 0.0]], dtype=torch.float64)
    # state 0: gain 1, change 0.4 (signal); state 1: gain 1, change 0.6 (noise);
    # state 2: greedy already (gain 0)
    previous = q + torch.tensor([[0.4, 0.0], [0.0, -0.6], [0.0, 0.0]], dtype=torch.float64)
    assert stable_ranking(q, probs, previous).tolist() == [True, False, False]


def test_mirror_gated_fit_is_the_logits_fit_where_the_ranking_is_stable_else_cross_entropy(
        ) -> None:
    """``mirror_fit="gated"``: with the previous critic equal to the current one the ranking
    is stable wherever π is not greedy and the step is the logits fit's (the same draws);
    with a previous critic far from it, the cross-entropy fit's; without one, too."""
    mdp, policy, R = _softmax_on_a_garnet()
    with torch.no_grad():
        Q = robust_q(mdp, policy.matrix().detach(), R)

    def grads(**kw: object) -> torch.Tensor:
        (sample,) = draws(policy, mdp, R, math.inf, pairs=2000, repeats=1, mirror=1.0, **kw)
        return flat(sample.grads)

    logits, cross_entropy = grads(mirror_fit="logits"), grads(mirror_fit="cross_entropy")
    assert (logits - cross_entropy).norm() > 0.1 * cross_entropy.norm()
    assert torch.allclose(grads(mirror_fit="gated", q_previous=Q), logits, atol=1e-12, rtol=0)
    far = Q + 100.0 * torch.arange(3, dtype=torch.float64)
    assert torch.equal(grads(mirror_fit="gated", q_previous=far), cross_entropy)
    assert torch.equal(grads(mirror_fit="gated"), cross_entropy)


def test_again_recomputes_the_gradient_at_the_current_parameters() -> None:
    mdp = make_tabular("garnet", n_states=6, n_actions=3, seed=3, reward="random")
    torch.manual_seed(0)
    policy = MLPPolicy(6, 3, hidden=(5,))
    (sample,) = draws(policy, mdp, 0.2, math.inf, pairs=500, repeats=1)
    assert sample.again is not None
    assert all(torch.equal(a, b) for a, b in zip(sample.again(), sample.grads, strict=True))
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.5)
    moved = sample.again()
    assert any(not torch.allclose(a, b) for a, b in zip(moved, sample.grads, strict=True))


@pytest.mark.parametrize(("horizon", "first"), [(1, [0, 1, 2]), (4, [0, 1, 2]),
                                               (4, [2, 0, 2, 1, 0])])
def test_vine_rollouts_are_unbiased_for_the_exact_robust_q(horizon: int,
                                                           first: list[int]) -> None:
    """``vine_q`` with the exact robust Q as its bootstrap and the exact V*: its mean at
    every (s, a) is the exact robust ``Q^π`` (the robust operator unrolled H times has the
    same fixed point), on a terminating random MDP, R = 0.2; also for copies whose first
    actions repeat (they share one rollout on these stochastic dynamics)."""
    mdp = random_mdp(n=6, A=3, terminate=True, seed=2)
    pi = random_policy(6, 3, seed=3)
    exact = evaluate_policy(mdp, pi, 0.2)
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    frozen = FrozenPolicy(None, env, table=pi)
    copies = 20_000
    states = torch.arange(6).repeat(copies)
    actions = torch.tensor(first).unsqueeze(1).expand(len(first), states.shape[0])
    q = vine_q(env, frozen, exact.Q.__getitem__, states, actions, mdp.gamma, 0.2,
               float(exact.m), horizon, env.generator).view(len(first), copies, 6)
    mean, se = q.mean(1).T, q.std(1).T / math.sqrt(copies)  # (6, K)
    target = exact.Q[:, first]
    z = (mean - target).abs() / se
    assert float(z.max()) < 4.5, (mean, target)
    assert float(se.max()) < 0.02  # a real test: the error bar resolves Q


def _bench_vine() -> ModuleType:
    """``scripts/bench_vine.py``, whose ``per_copy_vine`` is the literal vine."""
    path = Path(__file__).resolve().parents[1] / "scripts" / "bench_vine.py"
    spec = importlib.util.spec_from_file_location("bench_vine", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_vine_runs_one_rollout_per_distinct_first_action_with_the_same_result() -> None:
    """On CartPole's deterministic dynamics ``vine_q`` (one rollout per distinct (state,
    first action), terminated ones no longer stepped) equals the literal per-copy vine
    (``scripts/bench_vine.py``, every copy stepped H times), and simulates fewer transitions
    than its K x B x H."""
    env = BatchedCartPole(generator=torch.Generator().manual_seed(0))
    torch.manual_seed(0)
    policy = make_policy("mlp", 4, 2, (16,), "tanh", index_input=False)
    frozen = FrozenPolicy(policy, env)
    states = env.reset(256)
    actions = torch.randint(2, (4, 256), generator=torch.Generator().manual_seed(1))
    critic = lambda s: torch.stack([s[:, 0], -s[:, 2]], -1).to(torch.float64)  # noqa: E731
    args = (0.99, 0.1, 3.0, 40)
    q, transitions = vine_rollouts(env, frozen, critic, states, actions, *args,
                                   torch.Generator().manual_seed(2))
    reference = _bench_vine().per_copy_vine(env, frozen, critic, states, actions, *args,
                                            torch.Generator().manual_seed(2))
    torch.testing.assert_close(q, reference, rtol=1e-12, atol=1e-12)
    distinct = int(sum((actions == a).any(0).sum() for a in range(2)))  # pairs drawn
    assert transitions <= distinct * 40 < 4 * 256 * 40
    assert transitions < distinct * 40  # some copies fell within the 40 steps


def test_vine_copies_share_their_noise() -> None:
    """On deterministic dynamics (the Pendulum port) copies of one state that take the same
    first action return exactly the same score: every later draw is shared."""
    env = BatchedPendulum(gamma=0.99, generator=torch.Generator().manual_seed(0))
    policy = make_policy("mlp", 3, 1, (8,), "tanh", index_input=False, box=([-2.0], [2.0]))
    frozen = FrozenPolicy(policy, env)
    states = env.reset(64)
    first = torch.full((64, 1), 0.5, dtype=torch.float64)
    actions = torch.stack([first, first, -first])  # K = 3: two identical, one different
    critic = lambda s, a: torch.zeros(s.shape[0], dtype=torch.float64)  # noqa: E731
    q = vine_q(env, frozen, critic, states, actions, env.gamma, 0.1, -5.0, 20, env.generator)
    torch.testing.assert_close(q[0], q[1], rtol=0, atol=0)
    assert float((q[0] - q[2]).abs().max()) > 1e-3


def test_vine_and_the_entropy_bonus_belong_to_the_clipped_step() -> None:
    """One rule (``check_clipped_options``), used by the sampler and by the config check:
    vine rollouts and the entropy bonus need the clipped step."""
    from hydra import compose, initialize_config_dir

    from robust_ac.build import validate
    from robust_ac.config import ConfigError
    from robust_ac.paths import CONFIG_DIR
    from robust_ac.sampler import check_clipped_options

    check_clipped_options(0.2, 3, 0.01)  # the clipped step takes both
    for vine, ent_coef in ((3, 0.0), (0, 0.01)):
        with pytest.raises(ValueError, match="clipped step"):
            check_clipped_options(0.0, vine, ent_coef)
        overrides = ["env=cartpole", "algo=robust_ac", "algo.actor_step=gradient",
                     f"algo.vine_horizon={vine}",
                     f"algo.ent_coef={ent_coef}"]
        with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
            cfg = compose("config", overrides=overrides)
        with pytest.raises(ConfigError, match=r"algo\.actor_step='gradient'.*clipped step"):
            validate(cfg)
