"""Training methods and their registry: ``ALGORITHMS[name] = AlgorithmSpec(config, cls, needs)``.

``needs`` says what a method gets from the trainer: ``"model"`` the ``TabularMDP`` itself
(the exact-gradient methods, which are defined on the model), ``"tabular"`` a tabular
``BatchedEnv`` (the direct-policy srac and RARL's state-choosing adversary), ``"env"`` any
``BatchedEnv`` (the model-free robust and vanilla actor-critic, PPO), ``"box"`` a
``BatchedEnv`` with a Box action space (SAC).
"""

from __future__ import annotations

from dataclasses import dataclass

from robust_ac.algos.actor_critic import ActorCriticLearner, RobustActorCritic
from robust_ac.algos.base import Algorithm
from robust_ac.algos.ppo import RobustPPO
from robust_ac.algos.rarl import RARL
from robust_ac.algos.rpg import RobustPolicyGradient
from robust_ac.algos.sac import RobustSAC
from robust_ac.config import (
    ActorCriticConfig,
    AlgoConfig,
    PPOConfig,
    RARLConfig,
    RPGConfig,
    SACConfig,
)


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registered method: its config schema, its class and what it needs (see above)."""

    config: type[AlgoConfig]
    cls: type[Algorithm]
    needs: str


ALGORITHMS: dict[str, AlgorithmSpec] = {
    "rpg": AlgorithmSpec(RPGConfig, RobustPolicyGradient, "model"),  # Alg. 1
    "srpg": AlgorithmSpec(RPGConfig, RobustPolicyGradient, "model"),  # Alg. 2
    "pg": AlgorithmSpec(RPGConfig, RobustPolicyGradient, "model"),  # vanilla
    "robust_ac": AlgorithmSpec(ActorCriticConfig, RobustActorCritic, "env"),  # Alg. 4
    "ac": AlgorithmSpec(ActorCriticConfig, RobustActorCritic, "env"),  # vanilla
    "srac": AlgorithmSpec(ActorCriticConfig, RobustActorCritic, "tabular"),  # Alg. 6
    "rarl": AlgorithmSpec(RARLConfig, RARL, "tabular"),  # paper §7.4 baseline
    "robust_ppo": AlgorithmSpec(PPOConfig, RobustPPO, "env"),  # B + κD the PPO way
    "ppo": AlgorithmSpec(PPOConfig, RobustPPO, "env"),  # vanilla
    "robust_sac": AlgorithmSpec(SACConfig, RobustSAC, "box"),  # the robust soft-Q target
    "sac": AlgorithmSpec(SACConfig, RobustSAC, "box"),  # vanilla
}

__all__ = [
    "ALGORITHMS",
    "RARL",
    "ActorCriticLearner",
    "Algorithm",
    "AlgorithmSpec",
    "RobustActorCritic",
    "RobustPPO",
    "RobustPolicyGradient",
    "RobustSAC",
]
