# Any registered gymnasium id with a Box action space: python train.py env=gym_box env.name=<id>.
# env=gym with the box family's values (pendulum's); both run the slow path (a batch of
# single envs restored through unwrapped.state).
defaults:
  - gym
  - family/box     # the run's default R (configs/env/family/box.yaml)
  - _self_
family: box              # which per-family values the algorithm and model files apply (Box actions)
