# RARL (Pinto et al. 2017) as paper §7.4 adapts it: an adversary whose action is the next
# state (taken with probability train_R) and the agent alternate VANILLA actor-critic steps.
# The agent's policy is evaluated exactly at R like every other algorithm. Every
# actor-critic option is robust_ac.yaml's, so the comparison of paper Fig. 6 differs only in
# the training method. Needs a tabular env (the adversary's actions are states).
defaults:
  - robust_ac
  - _self_
name: rarl
train_R: ${R}            # the probability that the adversary picks the next state during training
agent_steps: 1           # the agent's actor-critic iterations per alternation, the adversary held fixed
adversary_steps: 1       # the adversary's actor-critic iterations per alternation, the agent held fixed
adversary_actor_lr: null # the adversary's actor step size (null: actor_lr)
adversary_critic_lr: null  # the adversary's critic step size (null: critic_lr)
