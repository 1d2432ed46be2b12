# Tabular softmax policy and a Q table.
policy: softmax
critic: tabular
policy_hidden: ${env.policy_hidden}   # unused by these classes
critic_hidden: ${env.critic_hidden}
activation: tanh
