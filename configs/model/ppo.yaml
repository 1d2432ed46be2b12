# robust_ppo / ppo: separate MLP policy and state-value critic (SB3's and CleanRL's PPO), with
# CleanRL's orthogonal initialisation; sizes are the SB3/CleanRL defaults on every env family.
policy: mlp
critic: mlp               # the state-value critic V(s) of robust_ac.algos.ppo
policy_hidden: [64, 64]
critic_hidden: [64, 64]
activation: tanh
policy_head_scale: 0.01   # the policy head's orthogonal gain (CleanRL: 0.01, a near-uniform start)
gaussian_mean: linear     # Box actions: the Gaussian's mean is linear (clipped to the Box when executed)
dtype: float32            # PPO's networks in float32 (SB3, CleanRL): exact evaluation still runs in float64
