# robust_sac / sac: SB3's SAC networks (ReLU, PyTorch's initialisation) for the tanh-squashed
# Gaussian actor and each of the twin Q critics (batched in one module), at half SB3's width
# (net_arch [256, 256]): on Pendulum-v1 (probe seed 10) [128, 128]'s greedy return was within
# 3.1 of [256, 256]'s from 6000 env steps on, at 2.3x the steps per second (docs/notes/lab_record.md).
policy: mlp               # the tanh-squashed Gaussian actor, an MLP giving mean and log-std
critic: mlp               # twin Q(s, a) critics over the observation and the normalised action
policy_hidden: [128, 128] # the actor's hidden layer sizes
critic_hidden: [128, 128] # each Q critic's hidden layer sizes
activation: relu          # the hidden layers' activation (SB3's ReLU)
policy_head_scale: 1.0    # PyTorch's initialisation of the actor's output layer (SB3's)
gaussian_mean: squashed   # the draw itself is squashed: a = c + h tanh(u), u Gaussian (SAC's actor)
dtype: float32            # SB3's and CleanRL's float32
