"""RARL (paper §7.4): the two-player env, the alternating training, the trainer hook-up."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from robust_ac import TabularMDP
from robust_ac.algos import ALGORITHMS
from robust_ac.algos.rarl import RARL, TwoPlayerView
from robust_ac.build import algo_config, validate
from robust_ac.config import RARLConfig
from robust_ac.envs import BatchedSimulator
from robust_ac.evaluation import Evaluator
from robust_ac.mdp import robust_value
from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

Chi2 = Callable[..., tuple[float, float]]


def trap_mdp() -> TabularMDP:
    """4 states, 2 actions; state 3 is a zero-reward trap that is hard to leave, so it is
    the state of lowest value for every policy."""
    n, A = 4, 2
    rng = np.random.default_rng(0)
    P = rng.dirichlet(np.ones(n), size=(n, A))
    P[3] = [[0.05, 0.05, 0.0, 0.9], [0.0, 0.0, 0.0, 1.0]]
    r = np.array([[1.0, 0.2], [0.2, 1.0], [1.0, 0.0], [0.0, 0.0]])
    return TabularMDP(P, r, 0.9, np.full(n, 1 / n))


def make_rarl(mdp: TabularMDP, R: float, seed: int = 0, **algo: object) -> RARL:
    overrides = ["algo=rarl", f"R={R}", *(f"algo.{k}={v}" for k, v in algo.items())]
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = validate(compose("config", overrides=overrides))
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(seed))
    return RARL(env, algo_config(cfg.algo), cfg.model, seed)


def on_worst(mdp: TabularMDP, algo: RARL, R: float) -> float:
    return Evaluator(mdp, R, train_R=R).tables(algo.tables())["rarl/adversary_on_worst"]


def test_registered_and_composes() -> None:
    assert ALGORITHMS["rarl"].cls is RARL
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = validate(compose("config", overrides=["algo=rarl", "R=0.2"]))
    node = OmegaConf.to_object(cfg.algo)
    assert isinstance(node, RARLConfig)
    assert node.train_R == 0.2 and node.critic_steps == 30


def test_rarl_shares_every_actor_critic_option_with_robust_ac() -> None:
    """A fair Fig. 6: RARL's AC machinery runs with robust_ac's settings."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        rarl = OmegaConf.to_container(compose("config", overrides=["algo=rarl"]).algo)
        rac = OmegaConf.to_container(compose("config", overrides=["algo=robust_ac"]).algo)
    shared = set(rac) - {"name", "train_R", "train_sigma"}
    assert {k: rarl[k] for k in shared} == {k: rac[k] for k in shared}


def test_two_player_views_step_the_contaminated_kernel(make_mdp: Callable[..., TabularMDP],
                                                       chi2: Chi2) -> None:
    """Agent view: next state ~ (1-R) p(.|s,a) + R δ_b with b ~ ν(.|s); adversary view: the
    same step with a ~ π(.|s) and reward -r(s, a)."""
    mdp = make_mdp(n=5, A=3, seed=3)
    R, s, a, b = 0.3, 1, 2, 4
    sim = BatchedSimulator(mdp, torch.Generator().manual_seed(0))
    agent = TwoPlayerView(sim, R, "agent")
    agent.hold(torch.eye(5, dtype=torch.float64)[[b] * 5])  # ν(.|s) = δ_b everywhere
    N = 40_000
    nxt, rew, _, *_ = agent.step(torch.full((N,), s), torch.full((N,), a))
    expected = (1 - R) * mdp.P[s, a].numpy()
    expected[b] += R
    stat, crit = chi2(np.bincount(nxt.numpy(), minlength=5), expected)
    assert stat < crit
    assert torch.allclose(rew, torch.full((N,), float(mdp.r[s, a]), dtype=rew.dtype))

    adversary = TwoPlayerView(sim, R, "adversary")
    adversary.hold(torch.eye(3, dtype=torch.float64)[[a] * 5])  # π(.|s) = δ_a everywhere
    nxt, rew, _, *_ = adversary.step(torch.full((N,), s), torch.full((N,), b))
    stat, crit = chi2(np.bincount(nxt.numpy(), minlength=5), expected)
    assert stat < crit
    assert torch.allclose(rew, torch.full((N,), -float(mdp.r[s, a]), dtype=rew.dtype))


@pytest.mark.slow  # a learning check: 80 iterations
def test_adversary_finds_the_worst_state_and_the_agent_improves(one_thread: None) -> None:
    mdp, R = trap_mdp(), 0.3
    algo = make_rarl(mdp, R, td_batch=64, critic_steps=10, pairs=32)
    evaluator = Evaluator(mdp, R)
    J0 = evaluator(algo.policy_matrix())["robust/worst_case_J"]
    start_on_worst = on_worst(mdp, algo, R)
    assert abs(start_on_worst - 0.25) < 0.1  # a near-uniform adversary at the start
    for t in range(80):
        metrics = algo.update(t)
    assert all(math.isfinite(v) for v in metrics.values())
    nu = algo.adversary_matrix()
    worst = int(robust_value(mdp, algo.policy_matrix(), R).argmin())
    assert worst == 3
    assert nu.argmax(-1).eq(worst).all(), nu  # from every state it jumps to the trap
    assert float(nu[:, worst].min()) > 0.9
    assert on_worst(mdp, algo, R) > 0.9
    J = evaluator(algo.policy_matrix())["robust/worst_case_J"]
    assert J > J0 + 0.2, (J0, J)


def test_state_dict_round_trip_continues_identically() -> None:
    mdp = trap_mdp()
    a = make_rarl(mdp, 0.2, td_batch=8, critic_steps=2, pairs=4)
    for t in range(3):
        a.update(t)
    b = make_rarl(mdp, 0.2, seed=1, td_batch=8, critic_steps=2, pairs=4)
    b.load_state_dict(copy.deepcopy(a.state_dict()))  # as a checkpoint: no shared tensors
    b.agent_view.generator.set_state(a.agent_view.generator.get_state())
    a.update(3)
    b.update(3)
    assert torch.equal(a.policy_matrix(), b.policy_matrix())
    assert torch.equal(a.adversary_matrix(), b.adversary_matrix())


def test_trainer_runs_rarl_and_evaluates_the_agent_at_R(tmp_path: Path) -> None:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[
            "algo=rarl", "env.n_states=5", "env.n_actions=3", "env.reward=random", "R=0.2",
            "iterations=4", "log_every=2", "algo.td_batch=8", "algo.critic_steps=2",
            "algo.pairs=4", "progress=false"])
    summary = train(cfg, tmp_path)
    assert summary["algo"] == "rarl" and summary["R"] == 0.2 and summary["train_R"] == 0.2
    assert math.isfinite(summary["worst_case_J"])
    assert json.loads((tmp_path / "summary.json").read_text())["iterations"] == 4
    assert np.load(tmp_path / "policy.npy").shape == (5, 3)
