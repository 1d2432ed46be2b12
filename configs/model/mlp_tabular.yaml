# The MLP actor with a Q-table critic.
policy: mlp
critic: tabular
policy_hidden: ${env.policy_hidden}
critic_hidden: ${env.critic_hidden}   # unused by the Q table
activation: tanh
