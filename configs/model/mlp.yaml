# MLP policy and MLP critic over observations (one-hot states on tabular envs); sizes from
# the env (the paper's 15/20 on its envs, 64-64 on classic control).
policy: mlp
critic: mlp
policy_hidden: ${env.policy_hidden}
critic_hidden: ${env.critic_hidden}
activation: tanh
policy_head_scale: ${env.policy_head_scale}   # 1: PyTorch's init; 0.01: a near-uniform initial policy (SB3, CleanRL)
gaussian_mean: linear   # Box actions only: the Gaussian's mean, linear (unbounded) | tanh (inside the Box)
dtype: ${env.net_dtype}   # the policy's and critic's parameters: float32 | float64
