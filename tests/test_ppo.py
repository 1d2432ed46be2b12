"""Robust PPO against independent answers: the exact robust advantage and gradient of a
tabular MDP (``robust_ac.mdp``, ``robust_ac.gradients``), and plain GAE at R = 0."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import random_mdp
from omegaconf import OmegaConf

from robust_ac.algos.ppo import RobustPPO
from robust_ac.collector import Collector
from robust_ac.config import PPOConfig
from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.gradients import robust_policy_gradient
from robust_ac.mdp import evaluate_policy
from robust_ac.targets import contaminate, gae, td_errors

MODEL = OmegaConf.create({"policy": "mlp", "critic": "mlp", "policy_hidden": [16],
                          "critic_hidden": [16], "activation": "tanh",
                          "policy_head_scale": 1.0, "gaussian_mean": "linear",
                          "dtype": "float64"})


def ppo_cfg(**kw: object) -> PPOConfig:
    base = {"name": "robust_ppo", "train_R": 0.2, "train_sigma": math.inf, "iterations": 10,
            "n_envs": 64, "n_steps": 32, "batch_size": 256, "n_epochs": 2,
            "learning_rate": 1e-3, "lr_schedule": "constant", "clip_range": 0.2,
            "clip_schedule": "constant", "gae_lambda": 0.9, "ent_coef": 0.0, "vf_coef": 0.5,
            "max_grad_norm": 0.5, "normalize_advantage": False, "normalize_obs": False,
            "normalize_reward": False, "log_std_init": 0.0, "d_term": True, "d_share": 0.5,
            "state_weighting": "visited", "mu": "rho", "worst_over": "auto",
            "memory_size": 64}
    base.update(kw)
    return PPOConfig(**base)  # type: ignore[arg-type]


def learner_on(mdp: object, seed: int = 0, **kw: object) -> RobustPPO:
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(seed))  # type: ignore[arg-type]
    return RobustPPO(env, ppo_cfg(**kw), MODEL, seed)


def exact_critic(learner: RobustPPO, mdp: object, R: float) -> torch.Tensor:
    """Give ``learner`` the exact robust V of its current policy as its critic (and m)."""
    pi = learner.policy.matrix().detach()
    ev = evaluate_policy(mdp, pi, R)  # type: ignore[arg-type]
    learner.values = lambda obs: ev.V[obs]  # type: ignore[method-assign]
    return ev


# ---------------------------------------------------------------------- pure functions
def test_contaminate_is_the_nominal_target_with_a_shifted_reward() -> None:
    r = torch.tensor([1.0, -2.0])
    reward, discount = contaminate(r, 0.9, 0.2, -3.0)
    assert discount == pytest.approx(0.72)
    assert torch.allclose(reward, r + 0.9 * 0.2 * -3.0)
    with pytest.raises(ValueError, match="R must lie"):
        contaminate(r, 0.9, 1.0, 0.0)


def sb3_gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last_values: np.ndarray,
            gamma: float, lam: float) -> np.ndarray:
    """SB3's ``RolloutBuffer.compute_returns_and_advantage``, written out: ``dones[t]`` is
    SB3's ``episode_starts[t + 1]`` (the env was done after step t, no time limits)."""
    T = rewards.shape[0]
    adv = np.zeros_like(rewards)
    last = np.zeros_like(rewards[0])
    for t in reversed(range(T)):
        next_values = last_values if t == T - 1 else values[t + 1]
        non_terminal = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_values * non_terminal - values[t]
        last = delta + gamma * lam * non_terminal * last
        adv[t] = last
    return adv


def test_gae_at_R0_is_sb3s_gae_on_the_same_trajectories() -> None:
    mdp = random_mdp(n=7, A=3, terminate=True, seed=3)
    learner = learner_on(mdp, train_R=0.0)
    V = torch.randn(7, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    learner.values = lambda obs: V[obs]  # type: ignore[method-assign]
    rollout = learner.collect()
    adv, returns = learner.advantages(rollout, rollout.rewards)
    # no time limits here: the successor of a live step is the next state acted in
    last_values = V[learner.collector.states].numpy()
    want = sb3_gae(rollout.rewards.numpy(), V[rollout.states].numpy(),
                   rollout.terminated.double().numpy(), last_values, mdp.gamma, 0.9)
    assert rollout.terminated.any()
    np.testing.assert_allclose(adv.numpy(), want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(returns.numpy(), want + V[rollout.states].numpy())


def test_gae_stops_at_episode_ends_and_bootstraps_truncations() -> None:
    deltas = torch.tensor([[1.0], [2.0], [4.0]])
    ends = torch.tensor([[False], [True], [False]])
    assert gae(deltas, ends, 0.5, 1.0).squeeze(1).tolist() == [2.0, 2.0, 4.0]
    # a truncated step bootstraps from its final state, a terminated one from 0
    delta = td_errors(torch.tensor([1.0, 1.0]), torch.zeros(2), torch.tensor([10.0, 10.0]),
                      torch.tensor([False, True]), 0.9, 0.0, 0.0)
    assert delta.tolist() == [pytest.approx(10.0), 1.0]


def test_robust_gae_of_an_inexact_critic_is_the_hand_computed_value() -> None:
    """Robust PPO's advantages on a 3-step rollout with an arbitrary (not the exact) critic,
    against numbers computed by hand. With the exact critic the discount of the sum is
    invisible (the errors average to 0); here replacing γ(1-R) = 0.72 by γ = 0.9, in the TD
    errors or in the GAE sum, changes the answer (0.646272 at t = 0 becomes 0.9063 with γ
    in both, 0.5868 with γ in the sum only)."""
    from robust_ac.collector import Rollout

    learner = learner_on(random_mdp(n=3, A=2, gamma=0.9, seed=0), train_R=0.2, gae_lambda=0.5)
    assert (learner.gamma, learner.R) == (0.9, 0.2)
    V = torch.tensor([1.0, 2.0, -0.5], dtype=torch.float64)  # not the policy's value
    learner.values = lambda obs: V[obs]  # type: ignore[method-assign]
    learner.worst = -1.0  # m
    col = lambda *x: torch.tensor(x)[:, None]  # noqa: E731  (T, B = 1)
    rollout = Rollout(states=col(0, 1, 2), actions=col(0, 0, 0),
                      log_probs=col(0.0, 0.0, 0.0).double(),
                      rewards=col(1.0, 0.0, 2.0).double(),
                      terminated=col(False, False, True), ends=col(False, False, True),
                      final_states=col(1, 2, 0), episode_returns=torch.zeros(0),
                      episode_lengths=torch.zeros(0, dtype=torch.long))
    adv, returns = learner.advantages(rollout, rollout.rewards)
    # γR m = 0.9 * 0.2 * -1 = -0.18; γ' = 0.9 * 0.8 = 0.72; γ'λ = 0.36
    # δ_0 = 1 - 0.18 + 0.72 * V(1) - V(0) = 1 - 0.18 + 1.44 - 1 = 1.26
    # δ_1 = 0 - 0.18 + 0.72 * V(2) - V(1) = -0.18 - 0.36 - 2 = -2.54
    # δ_2 = 2 - 0.18 + 0 (terminated)  - V(2) = 1.82 + 0.5 = 2.32
    # A_2 = 2.32; A_1 = -2.54 + 0.36 * 2.32 = -1.7048; A_0 = 1.26 + 0.36 * -1.7048 = 0.646272
    assert adv[:, 0].tolist() == pytest.approx([0.646272, -1.7048, 2.32], abs=1e-12)
    assert returns[:, 0].tolist() == pytest.approx([1.646272, 0.2952, 1.82], abs=1e-12)


# ---------------------------------------------------------------------- robust GAE vs exact A_R
@pytest.mark.parametrize("terminate", [False, True])
def test_robust_gae_is_unbiased_for_the_exact_robust_advantage(terminate: bool) -> None:
    """With the exact robust V as the critic, E[Â | s, a] = Q_R(s, a) - V_R(s): a z-test per
    pair over independent copies; the nominal target (m left out) fails it."""
    R = 0.3
    mdp = random_mdp(n=5, A=2, terminate=terminate, seed=11)
    learner = learner_on(mdp, seed=2, train_R=R, n_envs=4096, n_steps=12, d_term=False)
    ev = exact_critic(learner, mdp, R)
    learner._refresh_worst()
    assert learner.worst == pytest.approx(float(ev.m), abs=1e-12)  # m over every state
    rollout = learner.collect()
    adv, _ = learner.advantages(rollout, rollout.rewards)
    A = ev.Q - ev.V[:, None]
    pair = rollout.states * 2 + rollout.actions  # (T, B)

    def max_z(advantages: torch.Tensor) -> float:
        err = advantages - A.reshape(-1)[pair]
        per_copy = torch.zeros(10, pair.shape[1], dtype=torch.float64)
        per_copy.scatter_add_(0, pair, err)  # Σ over each copy's samples of each pair
        mean, sd = per_copy.mean(1), per_copy.std(1)
        return float((mean / (sd / math.sqrt(pair.shape[1]))).abs().max())

    assert max_z(adv) < 4.0
    learner.R = 0.0  # nominal robust-free target with the same V: biased by γR m
    nominal, _ = learner.advantages(rollout, rollout.rewards)
    assert max_z(nominal) > 8.0


# ---------------------------------------------------------------------- the gradient B + κD
def estimated_gradient(learner: RobustPPO, rounds: int) -> list[torch.Tensor]:
    """The first epoch's expected surrogate gradient (ratio 1, no clipping), summed over
    ``rounds`` rollouts after a burn-in one."""
    params = list(learner.policy.parameters())
    total = [torch.zeros_like(p) for p in params]
    learner.collect()
    for _ in range(rounds):
        rollout = learner.collect()
        adv, _ = learner.advantages(rollout, rollout.rewards)
        w, _ = learner.sample_weights(rollout)
        log_prob, _ = learner._log_prob_entropy(rollout.states.reshape(-1),
                                                rollout.actions.reshape(-1))
        surrogate = (w.reshape(-1) * adv.reshape(-1) * log_prob).mean()
        for acc, g in zip(total, torch.autograd.grad(surrogate, params), strict=True):
            acc += g
    return total


def cosine(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    x = torch.cat([t.reshape(-1) for t in a])
    y = torch.cat([t.reshape(-1) for t in b])
    return float(x @ y / (x.norm() * y.norm()))


@pytest.mark.parametrize("terminate", [False, True])
def test_expected_gradient_is_the_exact_robust_gradient_with_D_only(terminate: bool) -> None:
    """Discounted state weighting, exact critic: the estimator's gradient points along
    Theorem 3.2's (cosine >= 0.99 at 256 x 64 x 60 samples); without the D copies it does not
    where κ·D is large."""
    R = 0.4
    mdp = random_mdp(n=6, A=3, terminate=terminate, seed=5, reward_low=-2.0)
    exact: list[torch.Tensor] | None = None
    cos = {}
    for d_term in (True, False):
        learner = learner_on(mdp, seed=4, train_R=R, n_envs=256, n_steps=64,
                                  d_term=d_term, state_weighting="discounted")
        ev = exact_critic(learner, mdp, R)
        learner._refresh_worst()
        assert learner.d_probs is not None or not d_term  # the worst is a state here
        if exact is None:
            exact = robust_policy_gradient(mdp, learner.policy, R)
        cos[d_term] = cosine(estimated_gradient(learner, 60), exact)
        assert float(ev.m) < 0
    assert cos[True] >= 0.99, cos
    assert cos[False] < 0.97, cos


def test_collector_restarts_custom_copies_from_given_states() -> None:
    """Custom copies restart at ``start``'s states at episode ends and at the geometric
    restarts; episode statistics count only the episodes from ρ that ended on their own."""
    mdp = random_mdp(n=6, A=2, terminate=True, seed=1)
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    col = Collector(env, 8, env.generator)
    custom = torch.tensor([False] * 4 + [True] * 4)
    starts = lambda n: torch.full((n,), 5, dtype=torch.long)  # noqa: E731
    act = lambda s: (torch.zeros_like(s),) * 2 + (torch.zeros(s.shape, dtype=torch.float64),)  # noqa: E731
    col.restart(custom, starts(4))  # their first episode starts there too (not from ρ)
    out = col.rollout(act, 400, restart_prob=0.5, custom=custom, start=starts)
    after = out.states[1:][out.ends[:-1]]  # states right after an end
    rows = custom.expand(399, 8)[out.ends[:-1]]
    assert (after[rows] == 5).all()  # custom copies restart at the given state
    assert (after[~rows] != 5).any()  # the others from ρ
    assert out.ends.float().mean() > 0.4
    natural = out.terminated & ~custom  # every ρ-copy episode that terminated, none restarted
    assert out.episode_returns.numel() == int(natural.sum()) > 0


# ---------------------------------------------------------------------- the learner in a run
def test_logged_V_star_is_the_m_of_the_targets_and_the_memorys_min() -> None:
    """``robust/V_star`` is the value the targets use: the hard min of the critic over the
    worst-state memory (and ⊥'s 0 where the env can terminate), recomputed here."""
    from robust_ac.envs.classic import BatchedPendulum

    env = BatchedPendulum(0.99, torch.Generator().manual_seed(0), "cpu", None, {})
    learner = RobustPPO(env, ppo_cfg(train_R=0.1, n_envs=8, n_steps=16, batch_size=64,
                                     normalize_obs=True), MODEL, 0)
    seen: list[tuple[float, float]] = []
    advantages = learner.advantages

    def spy(rollout: object, rewards: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        V = learner.state_values(learner.memory.states)  # the critic the targets use
        seen.append((learner.worst, float(V.min())))
        return advantages(rollout, rewards)  # type: ignore[arg-type]

    learner.advantages = spy  # type: ignore[method-assign]
    for t in range(2):
        metrics = learner.update(t)
    assert metrics["robust/V_star"] == seen[-1][0] == seen[-1][1]
    assert metrics["robust/D_share"] == 0.5 and metrics["robust/kappa"] > 0
    assert len(learner.memory) == 64  # the capacity, refilled from the rollouts


def test_d_weights_give_the_d_copies_kappa_times_the_b_copies_weight() -> None:
    mdp = random_mdp(n=6, A=3, seed=5, reward_low=-2.0)  # no termination: |d_w| = 1
    learner = learner_on(mdp, train_R=0.4, d_share=0.25)
    exact_critic(learner, mdp, 0.4)
    learner._refresh_worst()
    rollout = learner.collect()
    w, ratio = learner.sample_weights(rollout)
    kappa = 0.9 * 0.4 / (1 - 0.9)  # γR/(1-γ), the paper's constant
    assert ratio == pytest.approx(kappa)
    d = learner.d_rows
    assert float(w[:, d].sum() / w[:, ~d].sum()) == pytest.approx(kappa)
    assert float(w.mean()) == pytest.approx(1.0)
    assert learner.d_starts is not None and learner.d_probs is not None
    worst = learner.d_starts[learner.d_probs.argmax()]  # the hard min: one state
    assert (rollout.states[1:][:, d][rollout.ends[:-1][:, d]] == worst).all()


TINY_PPO = ["algo.n_envs=8", "algo.n_steps=16", "algo.batch_size=32", "algo.n_epochs=2",
            "iterations=4", "log_every=2", "progress=false", "eval.episodes=4",
            "eval.rollouts=2", "eval.starts=4", "eval.candidates=4", "eval.max_steps=50"]


def _train(tmp_path: Path, *overrides: str) -> Path:
    from hydra import compose, initialize_config_dir

    from robust_ac.paths import CONFIG_DIR
    from robust_ac.trainer import train

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[*TINY_PPO, *overrides])
    train(cfg, tmp_path)
    return tmp_path


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_the_default_deep_run_is_robust_ppo_and_its_policy_plays_gymnasiums_env(
        tmp_path: Path, env_id: str) -> None:
    """``env=cartpole`` / ``env=pendulum`` without ``algo=`` train robust PPO; the saved
    policy carries its observation normaliser, so ``load_policy`` acts on raw gymnasium
    observations exactly as the trained policy does on normalised ones."""
    import gymnasium as gym

    from robust_ac import load_policy

    run = _train(tmp_path, f"env={env_id.split('-')[0].lower()}", "R=0.1")
    summary = json.loads((run / "summary.json").read_text())
    assert summary["algo"] == "robust_ppo" and summary["train_R"] == 0.1
    header = (run / "metrics.csv").read_text().splitlines()[0].split(",")
    for tag in ("losses/value_loss", "losses/policy_loss", "losses/entropy", "losses/approx_kl",
                "losses/clipfrac", "losses/explained_variance", "charts/SPS",
                "robust/V_star", "robust/kappa", "robust/D_share", "charts/total_env_steps"):
        assert tag in header, tag
    policy = load_policy(run)
    trained = torch.load(run / "checkpoint.pt", weights_only=False)["algorithm"]["policy"]
    assert torch.equal(policy.policy.state_dict()["obs_norm.mean"], trained["obs_norm.mean"])
    assert float(trained["obs_norm.count"]) > 4 * 8 * 16  # updated from every rollout
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    x = torch.as_tensor(obs, dtype=torch.float64)[None]
    norm = policy.policy.obs_norm
    want = ((x - norm.mean) / (norm.var + 1e-8).sqrt()).clamp(-10, 10).float()
    head = policy.policy.net(want)
    action, _ = policy.predict(obs, deterministic=True)
    if env_id == "CartPole-v1":
        assert action == int(head.argmax())
    else:
        assert np.allclose(action, head.clamp(-2, 2).detach().numpy()[0], atol=1e-6)
    env.step(action)


def test_resume_is_bit_for_bit() -> None:
    """state_dict and the env's generator continue a robust PPO run exactly (Pendulum: the
    D copies, the memory, the normalisers)."""
    import copy

    from robust_ac.envs.classic import BatchedPendulum

    def make() -> RobustPPO:
        env = BatchedPendulum(0.99, torch.Generator().manual_seed(0), "cpu", None, {})
        return RobustPPO(env, ppo_cfg(train_R=0.1, n_envs=8, n_steps=16, batch_size=64,
                                      normalize_obs=True, normalize_reward=True), MODEL, 0)

    algo = make()
    for t in range(2):
        algo.update(t)
    state, gen = copy.deepcopy(algo.state_dict()), algo.env.generator.get_state()
    for t in range(2, 4):
        algo.update(t)
    resumed = make()
    resumed.load_state_dict(state)
    resumed.env.generator.set_state(gen)
    for t in range(2, 4):
        resumed.update(t)
    for key, value in algo.policy.state_dict().items():
        assert torch.equal(value, resumed.policy.state_dict()[key]), key
    assert torch.equal(algo.memory.states, resumed.memory.states)


def test_every_env_config_has_a_default_algorithm() -> None:
    """``python train.py env=<e>`` without ``algo=`` composes for every env file: the paper's
    envs keep robust_ac, the deep envs get robust_ppo (docs/reference/envs_and_algorithms.md,
    "Algorithms")."""
    from hydra import compose, initialize_config_dir

    from robust_ac.paths import CONFIG_DIR

    deep = {"cartpole", "acrobot", "pendulum", "gym", "gym_box", "hopper", "walker2d",
            "halfcheetah", "inverted_pendulum"}
    envs = sorted(p.stem for p in (Path(CONFIG_DIR) / "env").glob("*.yaml"))
    assert deep < set(envs)
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        for env in envs:
            extra = ["env.name=CartPole-v1"] if env.startswith("gym") else []
            cfg = compose("config", overrides=[f"env={env}", *extra])
            assert cfg.algo.name == ("robust_ppo" if env in deep else "robust_ac"), env
            if env in deep:
                assert cfg.model.dtype == "float32" and cfg.algo.n_envs > 0
