# Direct parameterisation (π = θ in the product of simplices, projected) and a Q table.
policy: direct
critic: tabular
policy_hidden: ${env.policy_hidden}   # unused by these classes
critic_hidden: ${env.critic_hidden}
activation: tanh
policy_head_scale: ${env.policy_head_scale}   # 1: PyTorch's init; 0.01: a near-uniform initial policy (SB3, CleanRL)
gaussian_mean: linear   # Box actions only: the Gaussian's mean, linear (unbounded) | tanh (inside the Box)
dtype: ${env.net_dtype}   # the policy's and critic's parameters: float32 | float64
