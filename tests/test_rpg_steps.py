"""rpg's step rules: the scale-free default (policy mirror descent) and the paper's step."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import random_mdp
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from robust_ac.actions import normalized_advantage
from robust_ac.algos.rpg import RobustPolicyGradient
from robust_ac.build import algo_config, build, validate
from robust_ac.config import ConfigError
from robust_ac.gradients import robust_gradient_table
from robust_ac.mdp import TabularMDP, robust_value, robust_value_iteration
from robust_ac.paths import CONFIG_DIR
from robust_ac.policies import project_simplex


def compose_cfg(*overrides: str) -> DictConfig:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return validate(compose("config", overrides=["algo=rpg", *overrides]))


def _algo(mdp: TabularMDP, *overrides: str, R: float = 0.2) -> RobustPolicyGradient:
    cfg = compose_cfg(f"R={R}", *overrides)
    return RobustPolicyGradient(mdp, algo_config(cfg.algo), cfg.model, seed=0)


def _iterates(mdp: TabularMDP, steps: int, *overrides: str, R: float = 0.2) -> list[torch.Tensor]:
    algo = _algo(mdp, *overrides, R=R)
    out = []
    for t in range(steps):
        algo.update(t)
        out.append(algo.tables()["policy"])
    return out


def _scaled(mdp: TabularMDP, c: float) -> TabularMDP:
    return TabularMDP(mdp.P, c * mdp.r, mdp.gamma, mdp.rho)


MDPS = {"dense": lambda: random_mdp(8, 4, seed=1),
        "terminating": lambda: random_mdp(8, 4, terminate=True, seed=2)}


@pytest.mark.parametrize("model", ["direct", "softmax"])
@pytest.mark.parametrize("kind", sorted(MDPS))
@pytest.mark.parametrize("sigma", [math.inf, 5.0])
def test_pmd_iterates_do_not_depend_on_the_reward_scale(model: str, kind: str, sigma: float,
                                                        one_thread: None) -> None:
    """Rewards scaled by ``c``: the same iterates (at finite σ the smoothed objective is the
    same only with ``σ / c``: the soft-min temperature has the units of 1 / reward)."""
    mdp = MDPS[kind]()

    def run(m: TabularMDP, s: float) -> list[torch.Tensor]:
        return _iterates(m, 25, f"model={model}", f"algo.train_sigma={s}")

    base = run(mdp, sigma)
    for c in (100.0, 0.01):
        scaled = run(_scaled(mdp, c), sigma / c)
        for t, (a, b) in enumerate(zip(base, scaled, strict=True)):
            assert torch.allclose(a, b, atol=1e-10, rtol=0), (c, t, float((a - b).abs().max()))
    assert float((base[-1] - base[0]).abs().max()) > 0.1  # the policy did move


def test_the_paper_step_depends_on_the_reward_scale(one_thread: None) -> None:
    mdp = MDPS["dense"]()
    a = _iterates(mdp, 10, "algo.step=paper")[-1]
    b = _iterates(_scaled(mdp, 100.0), 10, "algo.step=paper")[-1]
    assert float((a - b).abs().max()) > 0.05  # the negative control: this test can fail


def test_the_paper_step_is_alg_1(one_thread: None) -> None:
    """``algo.step=paper``: ``θ ← Π(θ + lr ∇J_μ)`` with Theorem 3.2's gradient, verbatim."""
    mdp = MDPS["terminating"]()
    got = _iterates(mdp, 12, "algo.step=paper", "algo.lr=0.3", R=0.25)
    theta = torch.full((8, 4), 0.25, dtype=torch.float64)
    mu = torch.full((8,), 1.0 / 8, dtype=torch.float64)
    for t in range(12):
        theta = project_simplex(theta + 0.3 * robust_gradient_table(mdp, theta, 0.25,
                                                                    measure=mu))
        assert torch.allclose(got[t], theta, atol=1e-14, rtol=0), t


@pytest.mark.parametrize("model", ["direct", "softmax"])
@pytest.mark.parametrize("sigma", [math.inf, 3.0])
def test_pmd_improves_the_robust_value_in_every_state(model: str, sigma: float,
                                                      one_thread: None) -> None:
    mdp = random_mdp(10, 4, terminate=True, seed=5)
    algo = _algo(mdp, f"model={model}", f"algo.train_sigma={sigma}", R=0.3)
    V = robust_value(mdp, algo.tables()["policy"], 0.3, sigma)
    for t in range(30):
        algo.update(t)
        V_new = robust_value(mdp, algo.tables()["policy"], 0.3, sigma)
        assert (V_new >= V - 1e-10).all(), (t, float((V - V_new).max()))
        V = V_new


@pytest.mark.parametrize("seed", range(4))
def test_pmd_reaches_the_robust_optimum(seed: int, one_thread: None) -> None:
    mdp = random_mdp(12, 5, terminate=seed % 2 == 1, seed=10 + seed)
    R = 0.2
    J_star = float(mdp.rho @ robust_value_iteration(mdp, R)[0])
    policy = _iterates(mdp, 40, R=R)[-1]
    J = float(mdp.rho @ robust_value(mdp, policy, R))
    assert (J_star - J) <= 1e-9 * abs(J_star)


def test_normalized_advantage() -> None:
    gen = torch.Generator().manual_seed(0)
    Q = torch.randn(50, 5, generator=gen, dtype=torch.float64)
    pi = torch.softmax(torch.randn(50, 5, generator=gen, dtype=torch.float64), -1)
    A = normalized_advantage(Q, pi)
    assert torch.allclose(A.gather(1, Q.argmax(-1, keepdim=True)), torch.ones(50, 1,
                                                                               dtype=A.dtype))
    assert (A >= -1).all() and (A <= 1).all()
    assert torch.allclose(normalized_advantage(37.0 * Q, pi), A, atol=1e-13, rtol=0)
    greedy = torch.eye(5, dtype=torch.float64)[Q.argmax(-1)]
    assert normalized_advantage(Q, greedy).abs().max() == 0  # nothing to improve
    assert normalized_advantage(torch.zeros(3, 2, dtype=torch.float64),
                                torch.full((3, 2), 0.5, dtype=torch.float64)).abs().max() == 0


@pytest.mark.parametrize("eta", [0.1, 1.0, 30.0])
def test_both_mirror_steps_on_the_clipped_advantage_improve(eta: float) -> None:
    """``Σ_a π'(a|s) Q(s,a) >= Σ_a π(a|s) Q(s,a)`` for the projected and the exponentiated
    step, though the clip at -1 makes the direction no longer affine in Q."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        A_n = int(rng.integers(2, 7))
        Q = torch.as_tensor(rng.standard_normal((20, A_n)) * rng.exponential(size=(20, 1))
                            ** 3)
        pi = torch.as_tensor(rng.dirichlet(np.full(A_n, 0.3), size=20))
        adv = normalized_advantage(Q, pi)
        for new in (project_simplex(pi + eta * adv),
                    torch.softmax(torch.log(pi) + eta * adv, -1)):
            assert ((new * Q).sum(-1) >= (pi * Q).sum(-1) - 1e-12).all()


def test_pmd_needs_a_table_policy() -> None:
    cfg = compose_cfg("model=mlp")
    with pytest.raises(ConfigError, match=r"algo\.step=pmd with model\.policy=mlp.*"
                                          r"algo\.step=paper") as info:
        build(cfg)
    assert "\n" not in str(info.value)
    assert build(compose_cfg("model=mlp", "algo.step=paper")).algorithm is not None


@pytest.mark.parametrize(("override", "key"), [("algo.step=fast", "algo.step"),
                                               ("algo.eta=0", "algo.eta"),
                                               ("algo.eta=-1", "algo.eta")])
def test_bad_step_values_are_rejected(override: str, key: str) -> None:
    with pytest.raises(ConfigError, match=rf"invalid config: {key}="):
        compose_cfg(override)


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4", "fig7", "fig8"])
def test_the_paper_figures_keep_the_paper_step(fig: str) -> None:
    for algo in ("rpg", "pg", "srpg"):
        cfg = compose_cfg(f"+experiment={fig}", f"algo={algo}")
        assert (cfg.algo.step, cfg.algo.lr, cfg.algo.schedule) == ("paper", 0.1, "constant")
    assert compose_cfg().algo.step == "pmd"
