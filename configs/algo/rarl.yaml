# RARL (Pinto et al. 2017) as paper §7.4 adapts it: an adversary whose action is the next
# state (taken with probability train_R) and the agent alternate VANILLA actor-critic steps.
# The agent's policy is evaluated exactly at R like every other algorithm.
# Every actor-critic option equals configs/algo/robust_ac.yaml (tests/test_rarl.py checks it),
# so the comparison of paper Fig. 6 differs only in the training method.
defaults:
  - rarl_schema
  - _self_
name: rarl
train_R: ${R}         # the adversary's jump probability during training
train_sigma: inf      # unused (both players are vanilla)
optimizer: adam       # both players; as robust_ac
critic_optimizer: null  # null: the same as optimizer
actor_lr: 0.01
critic_lr: 0.01
critic_steps: 30      # T_c TD updates per AC iteration (each player)
td_batch: 256         # transitions per TD update (persistent chains)
pairs: 512            # M trajectories per actor step
mu: uniform           # s_0 ~ mu for B; TD restarts from mu (both players)
td_restart: 0.02      # per-step chance a TD chain restarts from mu
worst_over: all       # unused at R = 0 (vanilla TD)
max_horizon: 10000
agent_steps: 1        # agent AC iterations per alternation (adversary held fixed)
adversary_steps: 1    # adversary AC iterations per alternation (agent held fixed)
adversary_actor_lr: null   # null: actor_lr
adversary_critic_lr: null  # null: critic_lr
iterations: 500
