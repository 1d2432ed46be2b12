# env=gym_box's evaluation: env=gym's (the slow path, configs/eval/gym.yaml)
defaults:
  - gym
  - _self_
