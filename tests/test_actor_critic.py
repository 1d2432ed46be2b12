"""The robust actor-critic algorithm (Alg. 4/6): construction, metrics, determinism, resume."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from robust_ac.algos import ALGORITHMS
from robust_ac.algos.actor_critic import RobustActorCritic
from robust_ac.build import algo_config, validate
from robust_ac.config import ActorCriticConfig, ConfigError
from robust_ac.critics import MLPCritic, TabularCritic
from robust_ac.envs import BatchedSimulator, make_tabular
from robust_ac.evaluation import Evaluator
from robust_ac.mdp import TabularMDP
from robust_ac.paths import CONFIG_DIR
from robust_ac.policies import DirectPolicy, MLPPolicy

torch.set_num_threads(1)

METRICS = {"losses/value_loss", "robust/B_norm", "robust/D_norm", "charts/SPS",
           "losses/grad_norm"}


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def build(algo: str, mdp: TabularMDP, seed: int = 0, *overrides: str) -> RobustActorCritic:
    cfg = validate(compose_cfg(f"algo={algo}", *overrides))
    env = BatchedSimulator(mdp, torch.Generator().manual_seed(seed))
    algo_obj = ALGORITHMS[cfg.algo.name].cls(env, algo_config(cfg.algo), cfg.model, seed)  # type: ignore[call-arg]
    assert isinstance(algo_obj, RobustActorCritic)
    return algo_obj


SMALL = ("algo.critic_steps=5", "algo.td_batch=32", "algo.pairs=32")


@pytest.fixture(scope="module")
def garnet() -> TabularMDP:
    return make_tabular("garnet", n_states=8, n_actions=3, seed=0)


@pytest.mark.parametrize("name", ["robust_ac", "ac", "srac"])
def test_configs_compose_and_validate(name: str) -> None:
    cfg = compose_cfg(f"algo={name}", "R=0.2", "sigma=5")
    cfg = validate(cfg)
    assert isinstance(OmegaConf.to_object(cfg.algo), ActorCriticConfig)
    assert cfg.algo.name == name
    assert cfg.algo.train_R == (0.0 if name == "ac" else 0.2)
    assert cfg.algo.train_sigma == (5.0 if name == "srac" else math.inf)


def test_default_models(garnet: TabularMDP) -> None:
    for name, policy, critic in [("robust_ac", MLPPolicy, MLPCritic),
                                 ("ac", MLPPolicy, MLPCritic),
                                 ("srac", DirectPolicy, TabularCritic)]:
        algo = build(name, garnet, 0, *SMALL)
        assert isinstance(algo.policy, policy) and isinstance(algo.critic, critic)
    algo = build("robust_ac", garnet, 0, "model.policy=softmax", "model.critic=tabular")
    assert type(algo.policy).__name__ == "SoftmaxPolicy"
    assert isinstance(algo.critic, TabularCritic)
    mlp = build("robust_ac", garnet, 0, "model.policy_hidden=[7]", "model.critic_hidden=[9,4]")
    assert mlp.policy.net[0].out_features == 7
    assert [m.out_features for m in mlp.critic.net if hasattr(m, "out_features")] == [9, 4, 3]


def test_update_metrics(garnet: TabularMDP) -> None:
    algo = build("robust_ac", garnet, 0, *SMALL)
    metrics = algo.update(0)
    assert METRICS <= set(metrics)
    assert all(math.isfinite(v) for v in metrics.values())
    assert abs(metrics["robust/kappa"] - 0.9 * 0.15 / 0.1) < 1e-12  # no termination
    pi = algo.policy_matrix()
    assert pi.shape == (8, 3) and pi.dtype == torch.float64
    assert torch.allclose(pi.sum(-1), torch.ones(8, dtype=torch.float64))


class CountingEnv(BatchedSimulator):
    """A simulator that counts the transitions it simulates (every row of every step)."""

    transitions = 0

    def step(self, states, actions, *args, **kwargs):  # type: ignore[no-untyped-def]
        self.transitions += int(states.shape[0])
        return super().step(states, actions, *args, **kwargs)


def test_B_and_D_norms_and_the_step_rate_have_independent_answers() -> None:
    """On a one-state MDP every trajectory end is that state and nothing terminates, so
    ``B = D = ∇_θ Σ_a π_θ(a|s) Q(s,a) / (1-γ+γR)`` exactly (autograd of the fitted critic
    here) and ``g = (1 + κ) B``; ``charts/env_steps`` is the count of simulated transitions
    and ``charts/SPS`` at least that count over the wall time of the whole call."""
    import time

    r = torch.tensor([[1.0, 0.2, -0.5]], dtype=torch.float64)
    mdp = TabularMDP(torch.ones(1, 3, 1, dtype=torch.float64), r, 0.9,
                     torch.ones(1, dtype=torch.float64))
    cfg = validate(compose_cfg("algo=robust_ac", "algo.actor_step=gradient",
                               "algo.actor_steps=1", *SMALL))
    env = CountingEnv(mdp, torch.Generator().manual_seed(0))
    algo = RobustActorCritic(env, algo_config(cfg.algo), cfg.model, 0)
    before = copy.deepcopy(algo.policy)
    env.transitions = 0
    start = time.perf_counter()
    metrics = algo.update(0)
    elapsed = time.perf_counter() - start
    Q = algo.learner.fitted["critic"]  # the critic the sampler read (after the TD updates)
    params = [p for p in before.parameters() if p.requires_grad]
    surrogate = (before.probs(env.observe(torch.zeros(1, dtype=torch.long)))[0] * Q[0]).sum()
    grads = torch.autograd.grad(surrogate, params)
    c = 1 - 0.9 + 0.9 * 0.15
    expected = math.sqrt(sum(float((g * g).sum()) for g in grads)) / c
    assert expected > 1e-6
    for key in ("robust/B_norm", "robust/D_norm"):
        assert abs(metrics[key] - expected) <= 1e-9 * expected, key
    kappa = metrics["robust/kappa"]
    assert abs(metrics["losses/grad_norm"] - (1 + kappa) * expected) <= 1e-9 * expected
    assert metrics["charts/env_steps"] == env.transitions > 5 * 32  # T_c x td_batch and more
    assert metrics["charts/SPS"] >= env.transitions / elapsed


def test_entropy_metric_is_the_policys_mean_entropy_at_the_chains_states(
        garnet: TabularMDP) -> None:
    """``losses/entropy``: the mean of ``-Σ_a π log π`` over the TD chains' states after the
    update (numpy from the policy table), at most log A."""
    algo = build("robust_ac", garnet, 0, *SMALL)
    metrics = algo.update(0)
    pi = algo.policy_matrix().numpy()[algo.td.states.numpy()]
    expected = float(-(pi * np.log(pi)).sum(-1).mean())
    assert abs(metrics["losses/entropy"] - expected) < 1e-12
    assert 0.0 < metrics["losses/entropy"] <= math.log(3) + 1e-12


def test_vanilla_ac_has_no_d_term(garnet: TabularMDP) -> None:
    metrics = build("ac", garnet, 0, *SMALL).update(0)
    assert metrics["robust/D_norm"] == 0.0 and metrics["robust/kappa"] == 0.0


def test_srac_stays_on_the_simplex(garnet: TabularMDP) -> None:
    algo = build("srac", garnet, 0, "sigma=3", *SMALL)
    assert algo.sigma == 3.0
    for t in range(5):
        algo.update(t)
    pi = algo.policy_matrix()
    assert (pi >= 0).all() and torch.allclose(pi.sum(-1), torch.ones(8, dtype=torch.float64))
    assert not torch.allclose(pi, torch.full_like(pi, 1 / 3))  # it moved


def test_same_seed_same_run_other_seed_other_run(garnet: TabularMDP) -> None:
    runs = []
    for seed in (0, 0, 1):
        algo = build("robust_ac", garnet, seed, *SMALL)
        for t in range(3):
            algo.update(t)
        runs.append(algo.policy_matrix())
    assert torch.equal(runs[0], runs[1])
    assert not torch.allclose(runs[0], runs[2])


@pytest.mark.parametrize("name", ["robust_ac", "srac"])
def test_resume_is_bit_for_bit(garnet: TabularMDP, name: str) -> None:
    """state_dict (+ the trainer's generator state) continues a run exactly."""
    mdp = make_tabular("FrozenLake-v1")  # terminating, so TD chains reset
    algo = build(name, mdp, 3, *SMALL, "algo.td_restart=0.1")
    for t in range(3):
        algo.update(t)
    state = copy.deepcopy(algo.state_dict())
    gen_state = algo.env.generator.get_state()
    for t in range(3, 6):
        algo.update(t)
    straight = algo.policy_matrix(), algo.critic.table().detach().clone()

    resumed = build(name, mdp, 3, *SMALL, "algo.td_restart=0.1")
    resumed.load_state_dict(state)
    resumed.env.generator.set_state(gen_state)
    for t in range(3, 6):
        resumed.update(t)
    assert torch.equal(resumed.policy_matrix(), straight[0])
    assert torch.equal(resumed.critic.table().detach(), straight[1])


def test_invalid_measure_is_a_config_error(garnet: TabularMDP) -> None:
    with pytest.raises(ConfigError, match=r"algo\.mu"):
        build("robust_ac", garnet, 0, "algo.mu=nominal")


@pytest.mark.slow  # a learning check
def test_learns_on_small_garnet() -> None:
    """A short default-config run on G(12,6) improves the worst-case J well past uniform."""
    mdp = make_tabular("garnet", n_states=12, n_actions=6, seed=0)
    algo = build("robust_ac", mdp, 0, "algo.critic_steps=10", "algo.pairs=128")
    ev = Evaluator(mdp, 0.15)
    for t in range(60):
        algo.update(t)
    assert ev(algo.policy_matrix())["robust/normalized_score"] > 0.8


@pytest.mark.slow
@pytest.mark.parametrize("R", [0.15, 0.2])
def test_robust_ac_solves_garnet_30_20(R: float) -> None:
    """Paper Fig. 5 setting: G(30,20), MLP actor (15) and critic (20), the defaults at 500
    iterations (half the tabular family's budget since 1000 became the default: CI time)."""
    mdp = make_tabular("garnet", n_states=30, n_actions=20, seed=0)
    algo = build("robust_ac", mdp, 0, f"R={R}", "algo.iterations=500")
    assert algo.cfg.iterations == 500
    for t in range(algo.cfg.iterations):
        algo.update(t)
    assert Evaluator(mdp, R)(algo.policy_matrix())["robust/normalized_score"] > 0.95


@pytest.mark.slow
def test_srac_solves_taxi() -> None:
    mdp = make_tabular("taxi")
    algo = build("srac", mdp, 0, "R=0.1", "sigma=10")
    for t in range(150):
        algo.update(t)
    assert Evaluator(mdp, 0.1)(algo.policy_matrix())["robust/normalized_score"] > 0.95


def test_value_scale_uses_the_initial_policys_reward_moments() -> None:
    """``set_value_scale``: shift m/(1-γ) and scale RMS/(1-γ) of the rewards seen; a Q table
    starts at the shift."""
    from robust_ac.algos.actor_critic import set_value_scale
    from robust_ac.critics import MLPCritic as Net
    from robust_ac.critics import TabularCritic as Table
    from robust_ac.envs import BatchedSimulator as Sim
    from robust_ac.mdp import TabularMDP as MDP
    from robust_ac.policies import SoftmaxPolicy

    n, A, gamma = 4, 2, 0.9
    P = torch.full((n, A, n), 1.0 / n, dtype=torch.float64)
    r = torch.tensor([[1.0, 3.0]] * n, dtype=torch.float64)  # reward 1 or 3, each w.p. 1/2
    mdp = MDP(P, r, gamma, torch.full((n,), 1.0 / n, dtype=torch.float64))
    env = Sim(mdp, torch.Generator().manual_seed(0))
    policy = SoftmaxPolicy(n, A)  # uniform
    net = Net(n, A, hidden=(3,))
    shift, scale = set_value_scale(net, env, policy, env.reset(4096))
    assert abs(shift - 2.0 / (1 - gamma)) < 0.2  # mean 2
    assert abs(scale - 5.0 ** 0.5 / (1 - gamma)) < 0.2  # RMS sqrt((1 + 9) / 2)
    assert float(net.output.shift) == shift and float(net.output.scale) == scale
    table = Table(n, A)
    set_value_scale(table, env, policy, env.reset(64))
    assert float(table.values.detach().std()) == 0.0 and float(table.values[0, 0]) > 15.0


def test_linear_schedule_anneals_the_actor_step_to_zero_over_the_budget(
        garnet: TabularMDP) -> None:
    algo = build("robust_ac", garnet, 0, *SMALL, "algo.lr_schedule=linear",
                 "algo.critic_lr_schedule=constant", "algo.iterations=4",
                 "algo.actor_lr=0.02", "algo.critic_lr=0.1")
    lrs, critic_lrs = [], []
    for t in range(4):
        algo.update(t)
        lrs.append(algo.actor_optimizer.param_groups[0]["lr"])
        critic_lrs.append(algo.td.optimizer.param_groups[0]["lr"])
    assert lrs == pytest.approx([0.02, 0.015, 0.01, 0.005])
    assert critic_lrs == [0.1] * 4
    const = build("robust_ac", garnet, 0, *SMALL, "algo.lr_schedule=constant",
                  "algo.critic_lr_schedule=linear", "algo.iterations=4",
                  "algo.actor_lr=0.02", "algo.critic_lr=0.1")
    for t in range(4):
        const.update(t)
    assert const.actor_optimizer.param_groups[0]["lr"] == 0.02
    assert const.td.optimizer.param_groups[0]["lr"] == pytest.approx(0.025)  # the critic's


def test_policy_head_scale_gives_a_near_uniform_initial_policy(garnet: TabularMDP) -> None:
    default = build("robust_ac", garnet, 0, *SMALL)
    same = build("robust_ac", garnet, 0, *SMALL, "model.policy_head_scale=1.0")
    small = build("robust_ac", garnet, 0, *SMALL, "model.policy_head_scale=0.01")
    assert torch.equal(default.policy_matrix(), same.policy_matrix())  # 1: untouched
    spread = float((default.policy_matrix() - 1 / garnet.n_actions).abs().max())
    near = float((small.policy_matrix() - 1 / garnet.n_actions).abs().max())
    assert near < 0.02 * spread
    with pytest.raises(ConfigError):
        build("robust_ac", garnet, 0, *SMALL, "model.policy_head_scale=0")


def test_value_scale_takes_the_robust_horizon_where_the_worst_outcome_is_termination() -> None:
    """Rewards >= 0 and an env that can terminate (CartPole): V* = 0, the robust Q at R is the
    nominal Q at γ(1-R), so the units are 1/(1-γ(1-R)); with negative rewards (Acrobot) or no
    termination (Pendulum) they stay 1/(1-γ) at every R."""
    from robust_ac.algos.actor_critic import set_value_scale
    from robust_ac.critics import make_critic
    from robust_ac.envs.classic import CLASSIC
    from robust_ac.policies import make_policy

    gamma, R = 0.99, 0.2
    for env_id in ("CartPole-v1", "Acrobot-v1", "Pendulum-v1"):
        shifts = []
        for radius in (0.0, R):  # the same seed: the same rewards
            env = CLASSIC[env_id](gamma, generator=torch.Generator().manual_seed(0))
            box = ([-2.0], [2.0]) if env_id == "Pendulum-v1" else None
            n_actions = 1 if box else int(env.action_space.n)
            torch.manual_seed(0)
            policy = make_policy("mlp", env.obs_dim, n_actions, (8,), index_input=False,
                                 box=box)
            critic = make_critic("mlp", env.obs_dim, n_actions, (8,), index_input=False,
                                 continuous=box is not None)
            shifts.append(set_value_scale(critic, env, policy, env.reset(256), R=radius))
        (shift0, scale0), (shift, scale) = shifts
        ratio = (1 - gamma) / (1 - gamma * (1 - R)) if env_id == "CartPole-v1" else 1.0
        assert math.isclose(shift, shift0 * ratio, rel_tol=1e-9), env_id
        assert math.isclose(scale, scale0 * ratio, rel_tol=1e-9), env_id


def test_gym_box_takes_the_continuous_familys_values() -> None:
    """``env=gym_box`` is ``env=gym`` in the box family: robust_ac and its model take
    pendulum's values, and ``env=gym`` keeps the discrete family's (cartpole's)."""
    def of(*overrides: str) -> dict:
        return OmegaConf.to_container(compose_cfg("algo=robust_ac", *overrides), resolve=True)

    box, gym_env = of("env=gym_box", "env.name=Pendulum-v1"), of("env=gym", "env.name=CartPole-v1")
    for family, cfg in ((of("env=pendulum"), box), (of("env=cartpole"), gym_env)):
        assert cfg["gamma"] == family["gamma"]
        for group in ("algo", "model"):
            assert cfg[group] == family[group], group
    assert box["env"]["kind"] == gym_env["env"]["kind"] == "gym"
    assert box["algo"]["critic_steps"] != gym_env["algo"]["critic_steps"]  # families differ


def test_gated_fit_reads_the_critic_as_it_was_before_the_iterations_td_updates(
        garnet: TabularMDP) -> None:
    """``mirror_fit=gated`` (the tabular default) compares the critic with its copy from
    before this iteration's TD updates: a Q table on a tabular env, a frozen copy of the
    network elsewhere (CartPole); other fits take no copy."""
    from robust_ac.actions import FrozenPolicy, critic_table
    from robust_ac.envs.classic import CLASSIC

    algo = build("robust_ac", garnet, 0, *SMALL)
    learner = algo.learner
    assert algo.cfg.mirror_fit == "gated"
    frozen = FrozenPolicy(learner.policy, learner.env)
    before = critic_table(learner.critic, learner.env).detach().clone()
    snapshot = learner._critic_snapshot(frozen)
    learner.td.run(frozen, 5)
    assert torch.equal(snapshot, before)
    assert not torch.equal(critic_table(learner.critic, learner.env), before)
    assert build("robust_ac", garnet, 0, *SMALL, "algo.mirror_fit=cross_entropy"
                 ).learner._critic_snapshot(frozen) is None

    cfg = validate(compose_cfg("env=cartpole", "algo=robust_ac", "algo.actor_step=mirror",
                               "algo.vine_horizon=0",
                               "algo.ent_coef=0", *SMALL))
    env = CLASSIC["CartPole-v1"](0.99, generator=torch.Generator().manual_seed(0))
    cart = RobustActorCritic(env, algo_config(cfg.algo), cfg.model, 0).learner
    frozen = FrozenPolicy(cart.policy, env)
    states = env.reset(64)
    with torch.no_grad():
        before = cart.critic.q(env.observe(states)).clone()
    q_previous = cart._critic_snapshot(frozen)
    cart.td.run(frozen, 5)
    with torch.no_grad():
        assert torch.equal(q_previous(states), before)
        assert not torch.equal(cart.critic.q(env.observe(states)), before)


def test_logged_V_star_is_the_targets_worst_value_over_the_memory() -> None:
    """``robust/V_star`` (memory mode) is the V* of the TD targets: ``min(0, min_c Σ_a π(a|c)
    Q(c,a))`` over the memory's candidates at the start of the iteration, for the policy of
    the TD run and the critic it ends with (Acrobot: negative values, so ⊥ is not the
    worst), recomputed here."""
    from robust_ac.envs.classic import CLASSIC
    from robust_ac.targets import WORST_CANDIDATES

    cfg = validate(compose_cfg("env=acrobot", "algo=robust_ac", "algo.vine_horizon=0",
                               "algo.actor_step=gradient", "algo.actor_steps=1",
                               "algo.memory_size=16", "algo.ent_coef=0", *SMALL))
    env = CLASSIC["Acrobot-v1"](0.99, generator=torch.Generator().manual_seed(0))
    algo = RobustActorCritic(env, algo_config(cfg.algo), cfg.model, 0)
    for t in range(2):
        memory = algo.learner.memory
        assert memory is not None
        candidates = memory.lowest(WORST_CANDIDATES).clone()
        policy = copy.deepcopy(algo.policy)
        metrics = algo.update(t)
    with torch.no_grad():
        obs = env.observe(candidates)
        V = (policy.probs(obs) * algo.critic.q(obs)).sum(-1)
    expected = min(0.0, float(V.min()))
    assert expected < -1.0
    assert abs(metrics["robust/V_star"] - expected) <= 1e-9 * abs(expected)
