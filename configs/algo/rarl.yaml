# RARL (Pinto et al. 2017) as paper §7.4 adapts it: an adversary whose action is the next
# state (taken with probability train_R) and the agent alternate VANILLA actor-critic steps.
# The agent's policy is evaluated exactly at R like every other algorithm. Every
# actor-critic option is robust_ac.yaml's, so the comparison of paper Fig. 6 differs only in
# the training method. Needs a tabular env (the adversary's actions are states).
defaults:
  - robust_ac
  - _self_
name: rarl
train_R: ${R}         # the adversary's jump probability during training
agent_steps: 1        # agent AC iterations per alternation (adversary held fixed)
adversary_steps: 1    # adversary AC iterations per alternation (agent held fixed)
adversary_actor_lr: null   # null: actor_lr
adversary_critic_lr: null  # null: critic_lr
