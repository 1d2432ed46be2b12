# Any registered gymnasium id with a Box action space, with the continuous family's values
# (pendulum.yaml's): python train.py env=gym_box env.name=<id>. env=gym keeps the discrete
# family's; both run the slow path (a batch of single envs restored through unwrapped.state).
defaults:
  - gym
  - _self_
family: box         # Box actions
critic_lr: 0.0003     # the continuous-action family's values (pendulum.yaml: chosen on Pendulum at R=0.1, docs/results.md)
critic_steps: 300     # TD updates per iteration (Q(s, a) needs them: its action differences are small)
td_replay: 100000     # TD updates fit batches from the last 1e5 transitions (experience replay)
policy_head_scale: 0.01  # the Gaussian's mean starts near 0 (SB3/CleanRL's init)
ent_coef: 0.0         # no entropy bonus (CleanRL's continuous-action PPO default)
