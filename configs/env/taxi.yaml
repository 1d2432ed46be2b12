# gymnasium's Taxi-v4, its exact model (unwrapped.P); nature may move the taxi to any state.
kind: toy_text      # the schema: garnet | toy_text | classic | gym | npz
family: tabular     # the algorithms' defaults per env family: tabular | discrete | box
name: Taxi-v4       # the gymnasium id
gamma: 0.9        # the paper does not state its discount; 0.9 is this project's choice
policy_hidden: [15]   # the paper's actor sizes
critic_hidden: [20]
actor_lr: 0.01        # the actor-critic's Adam steps and actor batch for the paper's envs:
critic_lr: 0.01       # measured on the paper's Garnets (docs/results.md), not tuned per env
pairs: 512
critic_steps: 30      # T_c robust TD updates per iteration (the paper runs Alg. 3 30 times)
td_restart: 0.02      # exploring starts of the TD chains from the uniform mu (measured on the paper's envs)
value_scale: fixed    # the paper's critic Q = MLP (auto: in the units of the returns)
lr_schedule: constant # the paper's constant step
policy_head_scale: 1.0  # the MLP policy's output layer at init (PyTorch's default)
net_dtype: float64     # the networks' dtype (float64: exact comparisons with the closed-form oracles)
actor_step: mirror    # fit π to rpg's scale-free mirror-descent step (docs/method.md §4); the paper's figures pin gradient
actor_steps: 3        # optimiser steps per iteration towards the mirror target (chosen on FrozenLake 4x4, CliffWalking, G(30,20) seed 0-1 at R = 0.1: 1 and 10 each missed on one)
td_explore: 0.2       # TD chains take a uniform action w.p. 0.2, so Q is fitted at every action the mirror step reads
td_replay: 0          # TD updates fit the chains' newest transitions (Alg. 3)
vine_horizon: 0       # the actor step reads the critic's Q (Alg. 4)
ent_coef: 0.0         # no entropy bonus (the mirror step does not take one)
critic_lr_schedule: linear  # the critic's step decays to 0 over the budget (Adam's TD noise floor)
ac_iterations: 1000   # the actor-critic budget, the tabular family's (1000 vs 500 over the whole tabular study: docs/results.md)
observation: index    # index: the state (one-hot in the networks) | features: the env's own
kwargs: {}            # keyword arguments of gymnasium.make
