# MLP policy and MLP critic over observations (one-hot states on tabular envs). The other
# model files extend this one; the values per env family (env.family) live in `families`.
families:                # the values per env family that the keys below read
  tabular:               # the paper's sizes on its envs
    policy_hidden: [15]
    critic_hidden: [20]
    policy_head_scale: 1.0
  discrete:              # the SB3 and CleanRL sizes for classic control
    policy_hidden: [64, 64]
    critic_hidden: [64, 64]
    policy_head_scale: 1.0
  box:                   # chosen on Pendulum at R = 0.1 with robust_ac (with a head scale of 1 its runs stalled near -950)
    policy_hidden: [64, 64]
    critic_hidden: [64, 64]
    policy_head_scale: 0.01
policy: mlp              # the policy class: direct (π = θ on the simplices, projected), softmax (a table of logits) or mlp
critic: mlp              # the critic class: tabular (a Q table) or mlp
policy_hidden: ${.families.${env.family}.policy_hidden}  # the MLP policy's hidden layer sizes
critic_hidden: ${.families.${env.family}.critic_hidden}  # the MLP critic's hidden layer sizes
activation: tanh         # the hidden layers' activation: tanh, relu, elu or sigmoid
policy_head_scale: ${.families.${env.family}.policy_head_scale}  # the factor on the MLP policy's output layer at init, bias 0 (1: PyTorch's init; 0.01: a near-uniform initial policy, as SB3 and CleanRL)
gaussian_mean: linear    # the Gaussian policy's mean on Box actions: linear (unbounded, clipped when executed) or tanh (inside the Box)
# float64: float32 is 2x faster per Pendulum iteration but collapsed CartPole robust_ac on 2 of 3 seeds
dtype: float64           # the dtype of the networks' parameters: float64 or float32
