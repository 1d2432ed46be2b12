# MLP policy and MLP critic over observations (one-hot states on tabular envs); sizes from
# the env (the paper's 15/20 on its envs, 64-64 on classic control).
policy: mlp
critic: mlp
policy_hidden: ${env.policy_hidden}
critic_hidden: ${env.critic_hidden}
activation: tanh
