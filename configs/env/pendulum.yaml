# gymnasium's Pendulum-v1, batched in torch with gymnasium's exact dynamics (robust_ac.envs.classic).
kind: classic       # the schema: garnet | toy_text | classic | gym | npz
family: box         # the algorithms' defaults per env family: tabular | discrete | box
name: Pendulum-v1   # the gymnasium id
gamma: 0.99           # the usual discount of classic control
policy_hidden: [64, 64]   # the SB3 and CleanRL defaults for classic control
critic_hidden: [64, 64]
actor_lr: 0.001       # the actor-critic's family values for deep-RL envs: step sizes and pairs
critic_lr: 0.0003     # the continuous-action family (Box actions): critic_lr, critic_steps, td_replay, vine_horizon,
pairs: 2048           # policy_head_scale, actor_step, actor_steps chosen on Pendulum at R=0.1 (how: docs/results.md)
critic_steps: 300     # TD updates per iteration (Q(s, a) needs them: its action differences are small)
td_restart: 0.0       # whole episodes: no state table, so no uniform mu for exploring starts
value_scale: auto     # the critic in the units of the returns (r/(1-γ) is ~100 here; an MLP starts near 0)
lr_schedule: linear   # the actor's step decays linearly to 0 over the budget (the final policy settles)
policy_head_scale: 0.01  # the Gaussian's mean starts near 0 (SB3/CleanRL's init); with 1.0 the runs stalled near -950
net_dtype: float64     # the networks' dtype (model.dtype=float32 is 2x faster per Pendulum iteration but collapsed CartPole robust_ac on 2 of 3 seeds: docs/results.md)
actor_step: clipped   # Alg. 4's likelihood-ratio B + κD with PPO's clipped ratio (a trust region for the repeats)
actor_steps: 10       # optimiser steps per iteration on one sample (PPO's 10 epochs)
td_explore: 0.0       # TD chains follow π (Alg. 3)
td_replay: 100000     # TD updates fit batches from the last 1e5 transitions (experience replay)
vine_horizon: 50      # the clipped step's draws scored by 50-step rollouts with shared noise (TRPO's vine), not the critic's Q
ent_coef: 0.0         # no entropy bonus (CleanRL's continuous-action PPO default)
critic_lr_schedule: constant  # the critic's constant step
ac_iterations: 500    # the actor-critic budget (the measured classic-control runs)
max_episode_steps: null   # null: gymnasium's time limit (truncation, which bootstraps)
params: {}                # physical parameters (nominal: empty); see robust_ac.envs.classic PARAMS
