"""Every summary.json key against an independent answer; the evaluator's diagnostics; the
optimisation measure of the actor-critic; the chunked Alg. 5 estimates."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from test_mdp import bellman_eval, bellman_optimal  # the numpy references

from robust_ac import TabularMDP
from robust_ac.algos.actor_critic import optimisation_measure
from robust_ac.envs import BatchedSimulator
from robust_ac.evaluation import Evaluator
from robust_ac.paper_eval import paper_estimates
from robust_ac.paths import CONFIG_DIR
from robust_ac.policies import SoftmaxPolicy
from robust_ac.sampler import sample_robust_gradient
from robust_ac.trainer import train


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _mdp(run: Path) -> TabularMDP:
    with np.load(run / "mdp.npz") as d:
        return TabularMDP(d["P"], d["r"], float(d["gamma"]), d["rho"])


@pytest.mark.parametrize("algo", ["rpg", "robust_ac"])
def test_every_summary_key_against_numpy(tmp_path: Path, algo: str, one_thread: None) -> None:
    """J at R and at 0 by Bellman iteration, J* by value iteration, J_uniform, the scores,
    and the arg-max policy's J and gap."""
    R = 0.2
    overrides = [f"algo={algo}", f"R={R}", "env.n_states=7", "env.n_actions=3",
                 "env.reward=random", "env.seed=3", "iterations=6", "log_every=3",
                 "progress=false", "seed=4"]
    if algo == "robust_ac":
        overrides += ["algo.critic_steps=3", "algo.td_batch=16", "algo.pairs=16"]
    summary = train(compose_cfg(*overrides), tmp_path)
    assert summary == json.loads((tmp_path / "summary.json").read_text())
    mdp, pi = _mdp(tmp_path), np.load(tmp_path / "policy.npy")
    rho = mdp.rho.numpy()
    J = float(rho @ bellman_eval(mdp, pi, R))
    J_nominal = float(rho @ bellman_eval(mdp, pi, 0.0))
    J_star = float(rho @ bellman_optimal(mdp, R))
    uniform = np.full_like(pi, 1.0 / pi.shape[1])
    J_uniform = float(rho @ bellman_eval(mdp, uniform, R))
    greedy = np.eye(pi.shape[1])[pi.argmax(1)]  # the arg-max policy, as predict plays it
    J_greedy = float(rho @ bellman_eval(mdp, greedy, R))
    expected = {"worst_case_J": J, "nominal_J": J_nominal, "J_star": J_star,
                "J_uniform": J_uniform,
                "normalized_score": (J - J_uniform) / (J_star - J_uniform),
                "relative_gap": (J_star - J) / abs(J_star),
                "greedy_worst_case_J": J_greedy,
                "greedy_relative_gap": (J_star - J_greedy) / abs(J_star)}
    for key, value in expected.items():
        assert summary[key] == pytest.approx(value, rel=1e-9, abs=1e-11), key
    assert J_nominal != pytest.approx(J, abs=1e-6)  # R matters here: the keys are distinct
    if algo == "robust_ac":  # its MLP policy is not deterministic yet (rpg's pmd step is)
        assert J_greedy != pytest.approx(J, abs=1e-6)
    assert summary["iterations"] == 6 and summary["wall_s"] > 0
    assert (summary["algo"], summary["env"], summary["R"], summary["seed"]) == (
        algo, "garnet", R, 4)
    assert summary["train_R"] == R
    assert set(summary) == {*expected, "iterations", "wall_s", "elapsed_s", "algo", "env", "R",
                            "train_R", "seed", "time_setup_s", "time_train_s", "time_eval_s"}
    assert summary["time_setup_s"] + summary["time_train_s"] + summary["time_eval_s"] == \
        pytest.approx(summary["elapsed_s"], rel=1e-6, abs=1e-6)


def test_critic_error_and_adversary_on_worst_against_numpy(make_mdp, make_policy) -> None:
    mdp = make_mdp(n=5, A=2, terminate=True, seed=2)
    pi_t = make_policy(5, 2, seed=1)
    pi = pi_t.numpy()
    R = 0.3
    V = bellman_eval(mdp, pi, R)
    worst = min(V.min(), 0.0)
    Q = mdp.r.numpy() + mdp.gamma * ((1 - R) * mdp.P.numpy() @ V + R * worst)
    critic = torch.as_tensor(Q) + torch.tensor([[0.0, 0.5]] * 5)  # off by 0.5 in column 1
    nu = torch.full((5, 5), 0.1, dtype=torch.float64)
    nu[:, int(np.argmin(V))] = 0.6
    ev = Evaluator(mdp, 0.1, train_R=R)
    out = ev.tables({"policy": pi_t, "critic": critic, "critic_policy": pi_t,
                     "adversary": nu})
    assert out["losses/critic_sup_error"] == pytest.approx(0.5, abs=1e-9)
    assert out["rarl/adversary_on_worst"] == pytest.approx(0.6)
    assert out["robust/worst_case_J"] == pytest.approx(float(mdp.rho.numpy()
                                                             @ bellman_eval(mdp, pi, 0.1)))


@pytest.mark.parametrize("mu", ["uniform", "rho"])
def test_actor_critic_b_term_follows_its_measure(mu: str) -> None:
    """With γ = 0 the horizon is 0, so B = Σ_s μ(s) ∇ Σ_a π(a|s) Q(s,a): uniform and ρ give
    different, predictable gradients (a softmax policy: ∂/∂θ[s,a] = μ(s) π(a|s)(Q - V))."""
    n, A = 4, 3
    rng = np.random.default_rng(0)
    P = rng.dirichlet(np.ones(n), size=(n, A))
    rho = np.array([0.7, 0.2, 0.1, 0.0])
    mdp = TabularMDP(P, rng.uniform(size=(n, A)), 0.0, rho)
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(1))
    policy = SoftmaxPolicy(n, A)
    with torch.no_grad():
        policy.logits.copy_(torch.as_tensor(rng.normal(size=(n, A))))
    Q = torch.as_tensor(rng.uniform(size=(n, A)))
    measure = optimisation_measure(mu, env)
    weights = np.full(n, 1 / n) if mu == "uniform" else rho
    assert (measure is None) == (mu == "rho")
    pairs = 200_000
    g = sample_robust_gradient(policy, Q, env, 0.0, 0.0, math.inf, pairs,
                               env.generator, measure=measure).grads[0]
    with torch.no_grad():
        pi = policy.matrix()
        exact = torch.as_tensor(weights)[:, None] * pi * (Q - (pi * Q).sum(-1, keepdim=True))
    assert torch.allclose(g, exact, atol=4e-3), (g, exact)


def test_chunked_alg5_estimates_use_their_own_policies() -> None:
    """With one policy per chunk (max_chains = repeats), each estimate tracks its own J."""
    rng = np.random.default_rng(5)
    n, A = 3, 2
    mdp = TabularMDP(rng.dirichlet(np.ones(n), size=(n, A)), np.array([[1.0, 0.0]] * n), 0.5,
                     np.full(n, 1 / n))
    good = torch.tensor([[1.0, 0.0]] * n, dtype=torch.float64)  # reward 1 every step
    bad = torch.tensor([[0.0, 1.0]] * n, dtype=torch.float64)  # reward 0
    policies = torch.stack([good, bad, good])
    est = paper_estimates(mdp, policies, 0.0, samples=400, repeats=8, seed=0, max_chains=8)
    assert est.shape == (3, 8)
    means = est.mean(-1)
    assert means[0] > 1.5 and means[2] > 1.5 and abs(float(means[1])) < 1e-12
    whole = paper_estimates(mdp, policies, 0.0, samples=400, repeats=8, seed=0,
                            max_chains=4096)
    assert torch.allclose(means, whole.mean(-1), atol=0.2)


def test_nonnegative_rewards_robust_is_the_nominal_problem_at_discount_gamma_1_minus_R(
        tmp_path: Path) -> None:
    """docs/method.md §5: with rewards >= 0 and termination, nature's worst choice is ⊥
    (value 0), so robust TD's target is r + γ(1-R) Q' and the D term vanishes: robust_ac at
    (γ, R) is ac at discount γ(1-R), iterate for iterate (a terminating Garnet with rewards
    in [0, 1), Q table from 0, SGD)."""
    common = ["env.reward=random", "env.terminal_prob=0.2", "env.n_states=6",
              "env.n_actions=3", "model=softmax", "algo.optimizer=sgd", "algo.actor_lr=0.5",
              "algo.critic_lr=0.5", "algo.critic_steps=5", "algo.td_batch=32",
              "algo.pairs=64", "iterations=5", "log_every=5", "progress=false", "seed=3"]
    robust = train(compose_cfg("algo=robust_ac", "R=0.1", "gamma=0.9", *common), tmp_path / "a")
    vanilla = train(compose_cfg("algo=ac", "R=0.1", f"gamma={0.9 * (1 - 0.1)}", *common),
                    tmp_path / "b")
    pi_robust = np.load(tmp_path / "a" / "policy.npy")
    pi_vanilla = np.load(tmp_path / "b" / "policy.npy")
    assert not np.allclose(pi_robust, 1 / 3)  # it learned something
    np.testing.assert_allclose(pi_robust, pi_vanilla, atol=1e-9)
    assert robust["train_R"] == 0.1 and vanilla["train_R"] == 0.0
