# gymnasium's CartPole-v1, batched in torch with gymnasium's exact dynamics (robust_ac.envs.classic).
kind: classic       # the schema: garnet | toy_text | classic | gym | npz
name: CartPole-v1   # the gymnasium id
gamma: 0.99           # the usual discount of classic control
policy_hidden: [64, 64]   # the SB3 and CleanRL defaults for classic control
critic_hidden: [64, 64]
max_episode_steps: null   # null: gymnasium's time limit (truncation, which bootstraps)
params: {}                # physical parameters (nominal: empty); see robust_ac.envs.classic PARAMS
