# gymnasium's Acrobot-v1, batched in torch with gymnasium's exact dynamics (robust_ac.envs.classic).
kind: classic       # the schema: garnet | toy_text | classic | gym | npz
family: discrete    # the algorithms' defaults per env family: tabular | discrete | box
name: Acrobot-v1    # the gymnasium id
gamma: 0.99           # the usual discount of classic control
policy_hidden: [64, 64]   # the SB3 and CleanRL defaults for classic control
critic_hidden: [64, 64]
actor_lr: 0.001       # the actor-critic's family values for deep-RL envs: step sizes and pairs
critic_lr: 0.001      # chosen on CartPole (R=0.05, seed 0), value_scale on Acrobot (R=0, seed 0),
pairs: 2048           # used unchanged on every env of the family (docs/results.md)
critic_steps: 30      # TD updates per iteration (300 with policy_head_scale 0.01 rescued Acrobot seed 1 at R=0 but cost CartPole; docs/results.md)
td_restart: 0.0       # whole episodes: no state table, so no uniform mu for exploring starts
value_scale: auto     # the critic in the units of the returns (r/(1-γ) is ~100 here; an MLP starts near 0)
lr_schedule: linear   # the actor's step decays linearly to 0 over the budget (the final policy settles)
policy_head_scale: 1.0  # the MLP policy's output layer at init (1: PyTorch's; 0.01: near-uniform, as SB3/CleanRL)
net_dtype: float64     # the networks' dtype (model.dtype=float32 is 2x faster per Pendulum iteration but collapsed CartPole robust_ac on 2 of 3 seeds: docs/results.md)
actor_step: clipped   # Alg. 4's likelihood-ratio B + κD with PPO's clipped ratio (the Pendulum family's; adopted for the
actor_steps: 10       # discrete family after Acrobot seed 1 never reached the goal with Alg. 4's gradient step: docs/results.md)
td_explore: 0.0       # TD chains follow π (Alg. 3)
td_replay: 0          # TD updates fit the chains' newest transitions (Alg. 3)
vine_horizon: 50      # the clipped step's draws scored by 50-step rollouts with shared noise (TRPO's vine), not the critic's Q
ent_coef: 0.01        # PPO's entropy bonus for the clipped step (CleanRL's discrete-action PPO default; it kept Acrobot R=0.1 from collapsing to a deterministic policy: docs/results.md)
critic_lr_schedule: constant  # the critic's constant step
ac_iterations: 500    # the actor-critic budget (the measured classic-control runs)
max_episode_steps: null   # null: gymnasium's time limit (truncation, which bootstraps)
params: {}                # physical parameters (nominal: empty); see robust_ac.envs.classic PARAMS
