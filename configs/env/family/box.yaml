# @package _global_
# The box family's default radius (Box actions: Pendulum, the MuJoCo envs, env=gym_box;
# every env file names its family here in its defaults). At γ = 0.99 an equivalent horizon
# 1/(1-γ(1-R)) of 50 steps, the longest docs/guides/choosing_R.md measured (0.15 gave 6.3
# steps: Hopper and HalfCheetah lost most of their return at 17). R=... overrides it.
R: 0.01              # the uncertainty radius the policy is evaluated at (its worst-case J)
