"""Continuous actions: the Gaussian policy, Q(s, a), and the likelihood-ratio B/D terms
against exact gradients (docs/method.md §5)."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import Tensor

from robust_ac.actions import FrozenPolicy
from robust_ac.critics import ContinuousCritic
from robust_ac.envs import BatchedSimulator, Transition
from robust_ac.policies import GaussianPolicy, SoftmaxPolicy, make_policy
from robust_ac.sampler import sample_robust_gradient
from robust_ac.surrogates import clipped_ratio_surrogate, policy_entropy
from robust_ac.targets import state_values


class OneStep:
    """A one-step problem: s ~ N(0, 1) (1-d observation); the sampler at γ = 0 never steps."""

    gamma, can_terminate = 0.0, True
    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
    action_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
    device = torch.device("cpu")

    def __init__(self, seed: int) -> None:
        self.generator = torch.Generator().manual_seed(seed)

    def reset(self, size: int) -> Tensor:
        return torch.randn(size, 1, generator=self.generator, dtype=torch.float64)

    def step(self, states: Tensor, actions: Tensor) -> Transition:
        raise AssertionError("a one-step problem at gamma = 0 is never stepped")

    def observe(self, states: Tensor) -> Tensor:
        return states


def q_quadratic(states: Tensor, actions: Tensor) -> Tensor:
    """r(s, a) = -(a - s)^2 (= Q at γ = 0)."""
    return -((actions - states) ** 2).sum(-1)


def linear_gaussian() -> tuple[GaussianPolicy, tuple[float, float, float]]:
    """``a ~ N(w s + b, σ²)`` with w = 0.4, b = 0.3, σ = 0.8, and (w, b, σ²)."""
    policy = GaussianPolicy(1, 1, hidden=())
    with torch.no_grad():
        policy.net[0].weight.fill_(0.4)
        policy.net[0].bias.fill_(0.3)
        policy.log_std.fill_(math.log(0.8))
    return policy, (0.4, 0.3, 0.64)


def test_likelihood_ratio_gradient_matches_the_closed_form() -> None:
    """Linear-Gaussian policy a ~ N(w s + b, σ²), s ~ N(0, 1), reward -(a - s)²:
    J = -(w - 1)² - b² - σ², so ∇J = (-2(w - 1), -2b, -2σ²) for (w, b, log σ)."""
    env = OneStep(0)
    policy, (w, b, sigma2) = linear_gaussian()
    dummy = (env.reset(2), torch.zeros(2, dtype=torch.float64))
    sample = sample_robust_gradient(policy, q_quadratic, env, 0.0, 0.0, math.inf, 400_000,
                                    env.generator, worst=dummy)
    g_w, g_b, g_logstd = _by_name(policy, sample.grads)
    assert g_w == pytest.approx(-2 * (w - 1), abs=0.03)
    assert g_b == pytest.approx(-2 * b, abs=0.03)
    assert g_logstd == pytest.approx(-2 * sigma2, abs=0.03)


def _by_name(policy: GaussianPolicy, grads: list[Tensor]) -> tuple[float, float, float]:
    named = dict(zip([n for n, p in policy.named_parameters() if p.requires_grad], grads,
                     strict=True))
    return (float(named["net.0.weight"].sum()), float(named["net.0.bias"].sum()),
            float(named["log_std"].sum()))


def _softmax_problem(make_mdp: Any) -> tuple[Any, SoftmaxPolicy, Tensor]:
    """A terminating random MDP (5 states, 3 actions), a random softmax policy and a random
    critic table."""
    mdp = make_mdp(n=5, A=3, terminate=True, seed=4)
    policy = SoftmaxPolicy(5, 3)
    rng = np.random.default_rng(1)
    with torch.no_grad():
        policy.logits.copy_(torch.as_tensor(rng.normal(size=(5, 3))))
    return mdp, policy, torch.as_tensor(rng.normal(size=(5, 3)))


def test_all_actions_and_likelihood_ratio_agree_on_a_tabular_env(make_mdp) -> None:
    """Same expectation, different estimators: the discrete all-actions surrogate and the
    likelihood-ratio one with a leave-one-out baseline, on a terminating random MDP."""
    mdp, policy, Q = _softmax_problem(make_mdp)
    grads = []
    for lr in (False, True):
        env = BatchedSimulator(mdp, torch.Generator().manual_seed(7))
        grads.append(sample_robust_gradient(policy, Q, env, mdp.gamma, 0.2, math.inf, 200_000,
                                            env.generator, likelihood_ratio=lr).grads[0])
    assert torch.allclose(grads[0], grads[1], atol=0.02), (grads[0], grads[1])
    assert float(grads[0].abs().max()) > 0.05  # a real gradient, not zero vs zero


def test_gaussian_policy_clips_to_the_box_and_logs_unclipped_draws() -> None:
    policy = make_policy("mlp", 3, 1, (8,), "tanh", index_input=False,
                         box=([-2.0], [2.0]))
    assert isinstance(policy, GaussianPolicy) and policy.spec["kind"] == "gaussian"
    with torch.no_grad():
        policy.log_std.fill_(math.log(5.0))  # wide: many draws fall outside the Box
    obs = torch.zeros(1000, 3, dtype=torch.float64)
    gen = torch.Generator().manual_seed(0)
    raw = policy.sample_raw(obs, gen)[0]
    assert (raw.abs() > 2).any()
    clipped = policy.clip(raw)
    assert clipped.min() >= -2 and clipped.max() <= 2
    mean = policy.mean(obs)
    expected = (-0.5 * ((raw - mean) / 5.0) ** 2 - math.log(5.0)
                - 0.5 * math.log(2 * math.pi)).sum(-1)
    assert torch.allclose(policy.log_prob(obs, raw), expected)


def test_tanh_mean_stays_inside_the_box() -> None:
    """model.gaussian_mean=tanh: μ = c + h tanh(MLP(o)) for a Box [low, high], however
    large the network's output; the draws and their score are those of N(μ, σ²)."""
    policy = make_policy("mlp", 3, 2, (8,), "tanh", index_input=False,
                         box=([-2.0, 0.0], [2.0, 1.0]), gaussian_mean="tanh")
    assert isinstance(policy, GaussianPolicy) and policy.spec["mean"] == "tanh"
    obs = 100.0 * torch.randn(500, 3, generator=torch.Generator().manual_seed(0),
                              dtype=torch.float64)
    with torch.no_grad():
        policy.net[-1].weight.mul_(50.0)  # outputs far beyond the Box
        out, mean = policy.net(obs), policy.mean(obs)
    assert float(out.abs().max()) > 10
    torch.testing.assert_close(mean, torch.tensor([0.0, 0.5], dtype=torch.float64)
                               + torch.tensor([2.0, 0.5], dtype=torch.float64) * torch.tanh(out))
    assert bool((mean >= policy.low).all() and (mean <= policy.high).all())
    raw = policy.sample_raw(obs, torch.Generator().manual_seed(1))[0]
    expected = (-0.5 * (raw - mean) ** 2 - 0.5 * math.log(2 * math.pi)).sum(-1)  # σ = 1
    torch.testing.assert_close(policy.log_prob(obs, raw), expected)
    with pytest.raises(ValueError, match="finite Box"):
        make_policy("mlp", 3, 1, (8,), "tanh", index_input=False,
                    box=([-math.inf], [math.inf]), gaussian_mean="tanh")


def test_state_values_average_q_over_the_policy() -> None:
    """V(s) = E_{a~π} Q(s, a): for Q(s, a) = -a² and a ~ N(m, σ²), V = -(m² + σ²)."""
    policy = GaussianPolicy(1, 1, hidden=())
    with torch.no_grad():
        policy.net[0].weight.zero_()
        policy.net[0].bias.fill_(0.5)
        policy.log_std.fill_(math.log(0.3))
    critic = ContinuousCritic(1, 1, hidden=())

    def q_sa(obs: Tensor, actions: Tensor) -> Tensor:
        return -(actions ** 2).sum(-1)

    critic.q_sa = q_sa  # type: ignore[method-assign]
    V = state_values(policy, critic, torch.zeros(4, 1, dtype=torch.float64),
                     torch.Generator().manual_seed(0), samples=200_000)
    assert torch.allclose(V, torch.full((4,), -(0.25 + 0.09), dtype=torch.float64), atol=3e-3)


def test_frozen_policy_samples_and_greedy_on_pendulum() -> None:
    from robust_ac.envs.classic import BatchedPendulum

    env = BatchedPendulum(generator=torch.Generator().manual_seed(0))
    policy = make_policy("mlp", 3, 1, (16,), "tanh", index_input=False, box=([-2.0], [2.0]))
    frozen = FrozenPolicy(policy, env)
    states = env.reset(64)
    a = frozen.sample(states, env.generator)
    assert a.shape == (64, 1) and a.abs().max() <= 2
    g = frozen.greedy(states)
    assert torch.allclose(g, policy.clip(policy.mean(env.observe(states))).detach())
    step = env.step(states, a)
    assert step.rewards.shape == (64,)


def test_pathwise_gradient_matches_the_closed_form() -> None:
    """The pathwise (reparameterised) form of the same B term: same closed form as above."""
    env = OneStep(1)
    policy, (w, b, sigma2) = linear_gaussian()
    dummy = (env.reset(2), torch.zeros(2, dtype=torch.float64))
    sample = sample_robust_gradient(policy, q_quadratic, env, 0.0, 0.0, math.inf, 200_000,
                                    env.generator, worst=dummy, pathwise=True)
    g_w, g_b, g_logstd = _by_name(policy, sample.grads)
    assert g_w == pytest.approx(-2 * (w - 1), abs=0.02)
    assert g_b == pytest.approx(-2 * b, abs=0.02)
    assert g_logstd == pytest.approx(-2 * sigma2, abs=0.02)
    with pytest.raises(ValueError, match="needs a Gaussian policy"):
        sample_robust_gradient(SoftmaxPolicy(2, 2), q_quadratic, env, 0.0, 0.0, math.inf,
                               4, env.generator, worst=dummy, pathwise=True)


def test_clipped_gradient_is_the_likelihood_ratio_direction(make_mdp) -> None:
    """actor_step=clipped at θ_t: the same draws as the likelihood-ratio form, the same
    gradient up to one positive factor (its advantages are divided by their std), on the
    one-step Gaussian problem and on a tabular softmax policy."""
    policy, _ = linear_gaussian()
    dummy = (OneStep(0).reset(2), torch.zeros(2, dtype=torch.float64))
    grads = []
    for clip in (0.0, 0.2):
        env = OneStep(3)
        sample = sample_robust_gradient(policy, q_quadratic, env, 0.0, 0.0, math.inf, 5000,
                                        env.generator, worst=dummy, clip=clip)
        grads.append(torch.cat([g.reshape(-1) for g in sample.grads]))
    mdp, softmax, Q = _softmax_problem(make_mdp)
    for clip in (0.0, 0.2):
        tab = BatchedSimulator(mdp, torch.Generator().manual_seed(7))
        grads.append(sample_robust_gradient(softmax, Q, tab, mdp.gamma, 0.2, math.inf, 5000,
                                            tab.generator, likelihood_ratio=True,
                                            clip=clip).grads[0].reshape(-1))
    for plain, clipped in (grads[:2], grads[2:]):
        factor = float(clipped.norm() / plain.norm())
        assert factor > 0 and float(plain.norm()) > 1e-3
        torch.testing.assert_close(clipped, factor * plain, rtol=1e-9, atol=1e-12)


def test_clipped_repeats_stay_in_the_trust_region() -> None:
    """Many steps on one sample: the likelihood-ratio repeats (fresh draws each step) walk
    the mean to the optimum b = 0 from b = 0.3; the clipped ones stop once the draws'
    ratios leave [1 - ε, 1 + ε], a bounded move towards it."""
    moves = {}
    for clip in (0.0, 0.2):
        env = OneStep(5)
        policy, (_, b, _) = linear_gaussian()
        dummy = (env.reset(2), torch.zeros(2, dtype=torch.float64))
        sample = sample_robust_gradient(policy, q_quadratic, env, 0.0, 0.0, math.inf, 4000,
                                        env.generator, worst=dummy, clip=clip)
        optimizer = torch.optim.Adam(policy.parameters(), lr=0.01)
        grads = sample.grads
        for _ in range(300):
            optimizer.zero_grad()
            for p, g in zip(policy.parameters(), grads, strict=True):
                p.grad = -g
            optimizer.step()
            assert sample.again is not None
            grads = sample.again()
        moves[clip] = b - float(policy.net[0].bias)
    assert moves[0.0] == pytest.approx(0.3, abs=0.05)  # the plain repeats reach b = 0
    assert 0.01 < moves[0.2] < 0.15, moves  # towards it, inside the trust region


def test_policy_entropy_is_the_distributions_entropy() -> None:
    """``policy_entropy``: the Categorical's ``-Σ π log π`` and the Gaussian's
    ``Σ_d (log σ_d + ½ log 2πe)``, as torch.distributions computes them."""
    obs = torch.randn(7, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    discrete = make_policy("mlp", 3, 4, hidden=(5,), index_input=False)
    torch.testing.assert_close(policy_entropy(discrete, obs),
                               torch.distributions.Categorical(discrete.probs(obs)).entropy())
    gaussian = GaussianPolicy(3, 2, hidden=(5,), index_input=False)
    with torch.no_grad():
        gaussian.log_std.copy_(torch.tensor([-0.7, 0.4]))
    normal = torch.distributions.Normal(gaussian.mean(obs), gaussian.log_std.exp())
    torch.testing.assert_close(policy_entropy(gaussian, obs), normal.entropy().sum(-1))


def test_entropy_bonus_adds_beta_times_the_entropy_to_the_clipped_surrogate() -> None:
    """``ent_coef = β``: on the same draws, the clipped surrogate gains exactly ``β H`` per
    end (discrete), and on the one-step Gaussian problem the gradient gains exactly ``β``
    in log σ and nothing in the mean's parameters (``∂H/∂ log σ = 1``)."""
    policy = make_policy("mlp", 3, 4, hidden=(5,), index_input=False)
    obs = torch.randn(6, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    values = torch.randn(6, 4, generator=torch.Generator().manual_seed(3), dtype=torch.float64)

    def surrogate(beta: float) -> Tensor:
        return clipped_ratio_surrogate(policy, lambda s: values[s], torch.arange(6), obs,
                                  torch.Generator().manual_seed(5), 0.2, ent_coef=beta)()
    torch.testing.assert_close(surrogate(0.3) - surrogate(0.0),
                               0.3 * policy_entropy(policy, obs))
    grads = []
    for beta in (0.0, 0.05):
        gaussian, _ = linear_gaussian()
        env = OneStep(3)
        dummy = (OneStep(0).reset(2), torch.zeros(2, dtype=torch.float64))
        sample = sample_robust_gradient(gaussian, q_quadratic, env, 0.0, 0.0, math.inf, 500,
                                        env.generator, worst=dummy, clip=0.2, ent_coef=beta)
        grads.append(torch.cat([g.reshape(-1) for g in sample.grads]))
    expected = torch.cat([torch.full_like(p, 0.05 if name == "log_std" else 0.0).reshape(-1)
                          for name, p in gaussian.named_parameters()])
    assert float(expected.sum()) == pytest.approx(0.05)
    torch.testing.assert_close(grads[1] - grads[0], expected)
    with pytest.raises(ValueError, match="entropy bonus"):
        sample_robust_gradient(gaussian, q_quadratic, OneStep(3), 0.0, 0.0, math.inf, 4,
                               env.generator, worst=dummy, ent_coef=0.05)
