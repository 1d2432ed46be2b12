# gymnasium's InvertedPendulum-v5, batched on MuJoCo's own batched stepping with gymnasium's v5 obs, reward,
# termination, time limit and reset noise (robust_ac.envs.mujoco_batch).
defaults:
  - family/box           # the run's default R (configs/env/family/box.yaml)
  - _self_
kind: mujoco        # the schema: garnet | toy_text | classic | mujoco | gym | npz
family: box         # the algorithms' defaults per env family: tabular | discrete | box
name: InvertedPendulum-v5   # the gymnasium id
gamma: 0.99         # the usual discount of MuJoCo locomotion (SB3, CleanRL, RL Zoo)
max_episode_steps: null   # null: gymnasium's time limit (1000 steps, a truncation that bootstraps)
kwargs: {}          # gymnasium's keyword arguments (e.g. reset_noise_scale, ctrl_cost_weight)
params: {}          # physical parameters that differ from the model file's (nominal: {}); see robust_ac.envs.mujoco_batch
randomize: null     # domain randomisation: {name: [low, high], ...} or a configs/perturb grid's box, drawn per copy at every reset
threads: null       # the batch's simulation threads (null: the CPUs, at most 8)
