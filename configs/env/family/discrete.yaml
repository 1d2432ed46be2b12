# @package _global_
# The discrete family's default radius (classic control with Discrete actions, env=gym;
# every env file names its family here in its defaults). At γ = 0.99 an equivalent horizon
# 1/(1-γ(1-R)) of 50 steps, the longest docs/guides/choosing_R.md measured (0.15 gave 6.3
# steps, below what CartPole needs to see its reward). R=... on the command line overrides it.
R: 0.01              # the uncertainty radius the policy is evaluated at (its worst-case J)
