"""Robust SAC against independent answers: SB3's SAC target written out at R = 0, the robust
target and nature's worst soft value computed plainly from the same tensors, and the fitted
critic of a fixed policy against the exact robust Q of ``robust_ac.mdp``."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import random_mdp
from omegaconf import OmegaConf
from torch import Tensor

from robust_ac.algos.sac import RobustSAC
from robust_ac.config import SACConfig
from robust_ac.envs.classic import BatchedPendulum
from robust_ac.envs.protocol import Transition
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.mdp import TabularMDP, evaluate_policy
from robust_ac.policies import SquashedGaussianPolicy, squashed_log_prob
from robust_ac.targets import soft_q_target

MODEL = OmegaConf.create({"policy": "mlp", "critic": "mlp", "policy_hidden": [32],
                          "critic_hidden": [32, 32], "activation": "relu",
                          "policy_head_scale": 1.0, "gaussian_mean": "squashed",
                          "dtype": "float64"})


def sac_cfg(**kw: object) -> SACConfig:
    base = {"name": "robust_sac", "train_R": 0.2, "train_sigma": math.inf, "iterations": 10,
            "n_envs": 8, "n_steps": 8, "buffer_size": 10_000, "learning_starts": 16,
            "batch_size": 64, "gradient_steps": 0.5, "learning_rate": 1e-3, "tau": 0.005,
            "ent_coef_init": 1.0, "worst_over": "auto", "memory_size": 32, "worst_every": 4,
            "value_samples": 4}
    base.update(kw)
    return SACConfig(**base)  # type: ignore[arg-type]


class BoxActionMDP(BatchedSimulator):
    """A tabular MDP driven by a 1-D Box action ``y`` in [-1, 1]: action 0 is taken with
    probability ``w(y) = (1 + y) / 2``, action 1 otherwise. So ``Q(s, y) = w(y) Q[s, 0] +
    (1 - w(y)) Q[s, 1]`` exactly, and a policy over ``y`` is the tabular policy
    ``π(0|s) = E[w(y)]``."""

    def __init__(self, mdp: TabularMDP, generator: torch.Generator) -> None:
        assert mdp.n_actions == 2
        super().__init__(mdp, generator)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)

    def step(self, states: Tensor, actions: Tensor, adversary_states: Tensor | None = None,
             adversary_prob: float = 0.0) -> Transition:
        w = (1.0 + actions[:, 0].to(torch.float64).clamp(-1, 1)) / 2.0
        discrete = (self._uniform(states.shape[0]) >= w).long()
        return super().step(states, discrete)


def pendulum(seed: int = 0, max_steps: int | None = 200) -> BatchedPendulum:
    return BatchedPendulum(0.99, torch.Generator().manual_seed(seed), "cpu", max_steps, {})


def filled(learner: RobustSAC, collector_steps: int) -> RobustSAC:
    """``learner`` after ``collector_steps`` steps of its copies, with no gradient step."""
    learner.cfg.learning_starts = 10**9
    learner.cfg.n_steps = collector_steps
    learner.update(0)
    return learner


# ---------------------------------------------------------------------- the policy
def test_squashed_log_prob_is_the_change_of_variables() -> None:
    """``log π`` of ``tanh(u)`` against torch.distributions' Normal with the Jacobian of
    tanh, and against SB3's ``SquashedDiagGaussianDistribution`` where it is installed."""
    g = torch.Generator().manual_seed(0)
    mu, log_std = torch.randn(5, 2, generator=g, dtype=torch.float64), \
        torch.randn(5, 2, generator=g, dtype=torch.float64) * 0.5
    u = mu + log_std.exp() * torch.randn(5, 2, generator=g, dtype=torch.float64) * 3
    normal = torch.distributions.Normal(mu, log_std.exp())
    want = (normal.log_prob(u) - torch.log(1 - torch.tanh(u) ** 2)).sum(-1)
    assert torch.allclose(squashed_log_prob(u, mu, log_std), want, rtol=1e-10, atol=1e-10)
    # a density: it integrates to 1 over [-1, 1] (1-D, on a fine grid of y = tanh(u))
    y = torch.linspace(-1 + 1e-9, 1 - 1e-9, 400_001, dtype=torch.float64)
    dens = squashed_log_prob(torch.atanh(y)[:, None], torch.tensor([[0.3]]),
                             torch.tensor([[-0.2]])).exp()
    assert float(torch.trapezoid(dens, y)) == pytest.approx(1.0, abs=1e-6)
    sb3 = pytest.importorskip("stable_baselines3.common.distributions")
    dist = sb3.SquashedDiagGaussianDistribution(2).proba_distribution(mu, log_std)
    theirs = dist.log_prob(torch.tanh(u), u)  # SB3 adds 1e-6 inside its log(1 - tanh²)
    moderate = u.abs().max(-1).values < 2.0
    assert torch.allclose(squashed_log_prob(u, mu, log_std)[moderate], theirs[moderate],
                          atol=1e-3)


def test_policy_acts_inside_the_box_and_its_mean_is_the_squashed_mean() -> None:
    policy = SquashedGaussianPolicy(3, 2, (16,), "relu", torch.float64, False,
                                    [-2.0, 0.0], [2.0, 1.0])
    obs = torch.randn(64, 3, dtype=torch.float64)
    draws = policy.sample_raw(obs, torch.Generator().manual_seed(0), 8)
    assert bool((draws >= policy.low).all() and (draws <= policy.high).all())
    mu = policy.net(obs)[:, :2]
    want = torch.stack([2 * torch.tanh(mu[:, 0]), 0.5 + 0.5 * torch.tanh(mu[:, 1])], -1)
    assert torch.allclose(policy.mean(obs), want)
    y, log_prob = policy.rsample(obs, torch.Generator().manual_seed(1))
    assert torch.allclose(policy.log_prob(obs, policy.to_box(y[0])), log_prob[0], atol=1e-6)


def test_twin_critics_are_two_plain_mlps() -> None:
    learner = RobustSAC(pendulum(), sac_cfg(), MODEL, 0)
    x = torch.randn(10, 3, dtype=torch.float64)
    a = torch.rand(10, 1, dtype=torch.float64) * 2 - 1
    q = learner.critic(x, a)
    for i in range(2):
        assert torch.allclose(q[i], learner.critic.net.member(i)(torch.cat([x, a], -1))[:, 0])
    assert not torch.allclose(q[0], q[1])  # independently initialised


# ---------------------------------------------------------------------- the target
def plain_target(r: float, q1: float, q2: float, log_p: float, term: bool, alpha: float,
                 gamma: float, R: float, m: float) -> float:
    """The robust soft-Q target of one transition, written out."""
    nominal = 0.0 if term else min(q1, q2) - alpha * log_p
    return r + gamma * R * m + gamma * (1 - R) * nominal


@pytest.mark.parametrize("R", [0.0, 0.3])
def test_soft_q_target_is_the_formula(R: float) -> None:
    g = torch.Generator().manual_seed(4)
    r, log_p = torch.randn(6, generator=g), torch.randn(6, generator=g)
    q = torch.randn(2, 6, generator=g) * 5
    term = torch.tensor([False, True, False, True, False, False])
    got = soft_q_target(r, q, log_p, term, 0.7, 0.95, R, -4.0)
    for i in range(6):
        want = plain_target(float(r[i]), float(q[0, i]), float(q[1, i]), float(log_p[i]),
                            bool(term[i]), 0.7, 0.95, R, -4.0)
        assert float(got[i]) == pytest.approx(want, rel=1e-6, abs=1e-6)


def capture_target(learner: RobustSAC, monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """Run one gradient step of ``learner``; return the target it fitted, the α it used,
    the policy and target critics it used, and, drawn again from a copy of its generator,
    the batch's rows and the noise of the next actions."""
    import robust_ac.algos.sac as sac_module

    seen: dict[str, object] = {}

    def spy(*args: object, **kw: object) -> Tensor:
        y = soft_q_target(*args, **kw)  # type: ignore[arg-type]
        seen["y"] = y
        return y

    monkeypatch.setattr(sac_module, "soft_q_target", spy)
    gen = torch.Generator().manual_seed(0)
    gen.set_state(learner.env.generator.get_state())
    seen["policy"], seen["target"] = copy.deepcopy(learner.policy), copy.deepcopy(learner.target)
    learner.gradient_step()
    seen["alpha"] = float(learner.log_alpha.detach().exp())  # after its step, as the target
    n, d = int(learner.cfg.batch_size), learner.n_actions
    seen["rows"] = torch.randint(len(learner.buffer), (n,), generator=gen)
    torch.randn((1, n, d), generator=gen, dtype=learner.dtype)  # the actor's draw
    seen["eps"] = torch.randn((1, n, d), generator=gen, dtype=learner.dtype)[0]
    return seen


def sb3_next_values(policy: SquashedGaussianPolicy, target: torch.nn.Module,
                    next_obs: Tensor, eps: Tensor, features: Tensor) -> tuple[Tensor, Tensor]:
    """SB3's ``SAC.train``: ``actions_pi, log_prob = actor.action_log_prob(next_obs)``,
    ``th.min(th.cat(critic_target(next_obs, next_actions), 1), 1)`` — written with each twin
    as a plain MLP and torch.distributions for the squashed Gaussian (SB3's +1e-6)."""
    out = policy.net(next_obs)
    mu, log_std = out[:, :1], out[:, 1:].clamp(-20, 2)
    u = mu + log_std.exp() * eps
    a = torch.tanh(u)
    log_prob = (torch.distributions.Normal(mu, log_std.exp()).log_prob(u).sum(-1)
                - torch.log(1 - a**2 + 1e-6).sum(-1))
    x = torch.cat([features, a], -1)
    qs = torch.cat([target.net.member(i)(x) for i in range(2)], dim=1)  # type: ignore[operator, union-attr]
    return qs.min(dim=1).values, log_prob


def test_at_R0_the_target_is_sb3s_on_the_same_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    """SAC's target ``r + (1 - done) γ (min Q̄(s', a') - α log π(a'|s'))`` with SB3's
    ``dones`` (terminations only: a time limit stores the final observation and bootstraps),
    recomputed from the buffer's rows on Pendulum with episodes of 5 steps."""
    learner = filled(RobustSAC(pendulum(max_steps=5), sac_cfg(train_R=0.0), MODEL, 0), 12)
    data = learner.buffer.data
    assert not bool(data["terminated"][: len(learner.buffer)].any())
    seen = capture_target(learner, monkeypatch)
    rows = seen["rows"]
    assert isinstance(rows, Tensor)
    next_obs = data["next_states"][rows]
    q_min, log_prob = sb3_next_values(seen["policy"], seen["target"], next_obs,  # type: ignore[arg-type]
                                      seen["eps"], next_obs)  # type: ignore[arg-type]
    want = data["rewards"][rows] + 0.99 * (q_min - seen["alpha"] * log_prob)  # type: ignore[operator]
    assert torch.allclose(seen["y"], want, rtol=1e-5, atol=1e-5)  # type: ignore[arg-type]
    # the truncated steps (the 5th of every copy) bootstrap from their final state: the
    # dynamics continued from the 5th state with the stored action, not the next start
    obs, nxt = data["states"][:96].view(12, 8, 3), data["next_states"][:96].view(12, 8, 3)
    action = learner.policy.to_box(data["actions"][32:40])
    state = torch.stack([torch.atan2(obs[4, :, 1], obs[4, :, 0]), obs[4, :, 2],
                         torch.full((8,), 4.0, dtype=torch.float64)], -1)
    step = learner.env.step(state, action)
    assert bool(step.truncated.all()) and not bool(step.terminated.any())
    assert torch.allclose(nxt[4], learner.env.observe(step.final_states))
    assert not torch.allclose(nxt[4], obs[5])  # the next episode's start
    assert torch.allclose(nxt[3], obs[4])


@pytest.mark.parametrize(("terminate", "sigma", "shift"),
                         [(False, math.inf, 0.0), (False, math.inf, 50.0), (True, math.inf, 0.0),
                          (True, math.inf, 50.0), (True, 2.0, 0.0), (False, 0.5, 0.0)])
def test_robust_target_and_worst_value_from_the_same_tensors(
        monkeypatch: pytest.MonkeyPatch, terminate: bool, sigma: float, shift: float) -> None:
    """m = smin_σ over every state (and ⊥ = 0 where the MDP can end) of
    ``V̄(s) = mean_k [min_i Q̄_i(s, a_k) - α log π(a_k|s)]``, recomputed plainly with the
    refresh's own draws; then the target against the formula row by row. ``shift`` raises
    every value above 0: ⊥ is then nature's choice where the MDP can end, and only there."""
    R, gamma = 0.3, 0.9
    mdp = random_mdp(n=5, A=2, gamma=gamma, terminate=terminate, seed=2, reward_low=-1.0)
    env = BoxActionMDP(mdp, torch.Generator().manual_seed(1))
    learner = filled(RobustSAC(env, sac_cfg(train_R=R, train_sigma=sigma), MODEL, 0), 20)
    with torch.no_grad():  # values that differ by state, so that m is a real choice
        for p in learner.target.parameters():
            p.mul_(3.0)
        learner.target.net.biases[-1].add_(shift)
    gen = torch.Generator().manual_seed(0)
    gen.set_state(learner.env.generator.get_state())
    learner.refresh_worst()
    K = int(learner.cfg.value_samples)
    eps = torch.randn((K, 5, 1), generator=gen, dtype=torch.float64)
    out = learner.policy.net(torch.arange(5))
    mu, log_std = out[:, :1], out[:, 1:].clamp(-20, 2)
    alpha = float(learner.log_alpha.exp())
    V = []
    for s in range(5):
        vals = []
        for k in range(K):
            u = mu[s] + log_std[s].exp() * eps[k, s]
            a = torch.tanh(u)
            logp = float(torch.distributions.Normal(mu[s], log_std[s].exp()).log_prob(u).sum()
                         - torch.log(1 - a**2).sum())
            x = torch.cat([torch.eye(5, dtype=torch.float64)[s], a])[None]
            q = min(float(learner.target.net.member(i)(x)) for i in range(2))
            vals.append(q - alpha * logp)
        V.append(sum(vals) / K)
    choices = [*V, 0.0] if terminate else V
    want_m = (min(choices) if math.isinf(sigma) else
              -math.log(sum(math.exp(-sigma * v) for v in choices)) / sigma)
    assert learner.worst == pytest.approx(want_m, rel=1e-9, abs=1e-9)
    if shift and math.isinf(sigma):
        assert (learner.worst == 0.0) == terminate and learner.worst >= 0.0
    seen = capture_target(learner, monkeypatch)
    data, rows = learner.buffer.data, seen["rows"]
    assert isinstance(rows, Tensor)
    next_obs = data["next_states"][rows]
    q_min, log_prob = sb3_next_values(seen["policy"], seen["target"],  # type: ignore[arg-type]
                                      next_obs, seen["eps"],  # type: ignore[arg-type]
                                      torch.eye(5, dtype=torch.float64)[next_obs])
    term = data["terminated"][rows]
    assert bool(term.any()) == terminate
    y = seen["y"]
    assert isinstance(y, Tensor)
    for i in range(0, len(rows), 5):
        want = plain_target(float(data["rewards"][rows[i]]), float(q_min[i]), float(q_min[i]),
                            float(log_prob[i]), bool(term[i]), float(seen["alpha"]),  # type: ignore[arg-type]
                            gamma, R, want_m)
        assert float(y[i]) == pytest.approx(want, rel=1e-5, abs=1e-5)


# ---------------------------------------------------------------------- a known robust value
def induced_policy(policy: SquashedGaussianPolicy, n: int) -> Tensor:
    """``π(0|s) = E[(1 + tanh(u)) / 2]``, u ~ N(μ_s, σ_s), by Gauss-Hermite quadrature."""
    x, w = np.polynomial.hermite_e.hermegauss(80)
    with torch.no_grad():
        mu, log_std = policy.gaussian(torch.arange(n))
    u = mu.numpy() + np.exp(log_std.numpy()) * x[None, :]
    p0 = (w[None, :] * (1 + np.tanh(u)) / 2).sum(1) / math.sqrt(2 * math.pi)
    return torch.as_tensor(np.stack([p0, 1 - p0], 1))


@pytest.mark.slow
@pytest.mark.parametrize("terminate", [False, True])
def test_fitted_critic_is_the_exact_robust_value_of_its_policy(terminate: bool) -> None:
    """The actor and α frozen (α ≈ 0: the soft value is the plain one), the critics fit the
    robust target with m over every state (⊥ too where the MDP can end: nature's choice when
    every value is positive). The fitted value ``E_y[min_i Q̄_i(s, y)]`` of every state is the
    exact robust ``V^π`` of ``mdp.evaluate_policy`` within 0.12 (values of order 1; the twin
    minimum biases SAC's critic low by a few hundredths at this noise), while the nominal
    ``V^π`` is more than 0.35 away; nature's worst value m within 0.1."""
    R, gamma = 0.5, 0.7
    mdp = random_mdp(n=4, A=2, gamma=gamma, terminate=terminate, seed=5,
                     reward_low=0.0 if terminate else -1.0)
    mdp = TabularMDP(mdp.P, mdp.r, gamma, torch.full((4,), 0.25, dtype=torch.float64))
    env = BoxActionMDP(mdp, torch.Generator().manual_seed(3))
    learner = RobustSAC(env, sac_cfg(train_R=R, n_envs=32, n_steps=30, learning_starts=0,
                                     batch_size=128, gradient_steps=1.0, learning_rate=3e-3,
                                     tau=0.1, ent_coef_init=1e-9, worst_every=10,
                                     value_samples=16), MODEL, 0)
    for opt in (learner.actor_opt, learner.alpha_opt):
        for group in opt.param_groups:
            group["lr"] = 0.0
    learner.update(0)
    for group in learner.critic_opt.param_groups:  # a smaller step to settle the fit
        group["lr"] = 3e-4
    learner.cfg.tau = 0.02
    learner.update(1)
    pi = induced_policy(learner.policy, 4)
    ev, nominal = evaluate_policy(mdp, pi, R), evaluate_policy(mdp, pi, 0.0)
    if terminate:
        assert float(ev.m) == 0.0 and learner.worst == 0.0
    else:
        assert learner.worst == pytest.approx(float(ev.m), abs=0.1)
    with torch.no_grad():
        learner.log_alpha.fill_(-60.0)  # V̄ without the entropy term
        fitted = learner.soft_values(torch.arange(4))
    err = float((fitted - ev.V).abs().max())
    assert err < 0.12, (fitted, ev.V)
    assert float((nominal.V - ev.V).abs().min()) > 0.35


# ---------------------------------------------------------------------- runs
TINY_SAC = ["algo.n_envs=4", "algo.n_steps=10", "algo.batch_size=32", "algo.learning_starts=20",
            "algo.memory_size=16", "algo.worst_every=5", "model.policy_hidden=[16]",
            "model.critic_hidden=[16]", "iterations=3", "log_every=1", "progress=false",
            "eval.episodes=2", "eval.rollouts=2", "eval.starts=4", "eval.candidates=4",
            "eval.max_steps=50", "env.max_episode_steps=10"]


def test_run_logs_sacs_tags_and_its_policy_plays_the_mean_action(tmp_path: Path) -> None:
    """``algo=robust_sac`` through the trainer: SB3/CleanRL's SAC tags in metrics.csv, and
    ``load_policy`` plays ``c + h tanh(μ(o))`` on gymnasium's own Pendulum-v1."""
    from hydra import compose, initialize_config_dir

    from robust_ac import load_policy
    from robust_ac.paths import CONFIG_DIR
    from robust_ac.trainer import train

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[*TINY_SAC, "env=pendulum", "algo=robust_sac",
                                           "R=0.1"])
    train(cfg, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["algo"] == "robust_sac" and summary["env_steps"] == 3 * 10 * 4
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    for tag in ("losses/qf1_loss", "losses/qf2_loss", "losses/actor_loss", "losses/alpha",
                "losses/alpha_loss", "charts/episodic_return", "charts/SPS",
                "charts/total_env_steps", "robust/V_star"):
        assert tag in header, tag
    policy = load_policy(tmp_path)
    trained = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["algorithm"]
    assert len(trained["buffer"]["data"]["states"]) == 120  # the buffer travels along
    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    head = policy.policy.net(torch.as_tensor(obs)[None].float())
    action, _ = policy.predict(obs, deterministic=True)
    assert np.allclose(action, 2 * torch.tanh(head[0, :1]).detach().numpy(), atol=1e-6)
    assert action.shape == (1,) and env.action_space.contains(action)
    env.step(action)


def test_sac_is_refused_on_discrete_actions() -> None:
    from hydra import compose, initialize_config_dir

    from robust_ac.build import validate
    from robust_ac.errors import ConfigError
    from robust_ac.paths import CONFIG_DIR

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["env=cartpole", "algo=sac"])
    with pytest.raises(ConfigError, match="needs Box actions"):
        validate(cfg)


def test_resume_is_bit_for_bit() -> None:
    """state_dict (the replay buffer included) and the env's generator continue a robust
    SAC run exactly: memory, m, α, the critics and their targets."""
    def make() -> RobustSAC:
        return RobustSAC(pendulum(max_steps=20), sac_cfg(train_R=0.1), MODEL, 0)

    algo = make()
    for t in range(3):
        algo.update(t)
    assert algo.updates > 0 and algo.worst != 0.0
    state, gen = copy.deepcopy(algo.state_dict()), algo.env.generator.get_state()
    for t in range(3, 6):
        algo.update(t)
    resumed = make()
    resumed.load_state_dict(state)
    resumed.env.generator.set_state(gen)
    for t in range(3, 6):
        resumed.update(t)
    for a, b in ((algo.policy, resumed.policy), (algo.critic, resumed.critic),
                 (algo.target, resumed.target)):
        for key, value in a.state_dict().items():
            assert torch.equal(value, b.state_dict()[key]), key
    assert torch.equal(algo.log_alpha, resumed.log_alpha)
    assert algo.worst == resumed.worst and torch.equal(algo.memory.states,
                                                       resumed.memory.states)
    # the test can fail: without the buffer the resumed run differs
    state["buffer"] = {"data": {}, "size": 0, "cursor": 0}
    refilled = make()
    refilled.load_state_dict(state)
    refilled.env.generator.set_state(gen)
    for t in range(3, 6):
        refilled.update(t)
    assert not torch.equal(next(iter(refilled.policy.parameters())),
                           next(iter(algo.policy.parameters())))
