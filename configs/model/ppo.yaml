# robust_ppo / ppo: separate MLP policy and state-value critic (SB3's and CleanRL's PPO), with
# CleanRL's orthogonal initialisation; sizes are the SB3/CleanRL defaults on every env family.
policy: mlp               # the policy class (an MLP over observations)
critic: mlp               # the critic class, here the state-value critic V(s) of robust_ac.algos.ppo
policy_hidden: [64, 64]   # the MLP policy's hidden layer sizes
critic_hidden: [64, 64]   # the MLP critic's hidden layer sizes
activation: tanh          # the hidden layers' activation: tanh, relu, elu or sigmoid
policy_head_scale: 0.01   # the orthogonal gain of the policy's output layer (CleanRL's 0.01, a near-uniform start)
gaussian_mean: linear     # the Gaussian policy's mean on Box actions: linear (clipped to the Box when executed) or tanh
dtype: float32            # the dtype of the networks' parameters, float32 as SB3 and CleanRL (exact evaluation still runs in float64)
