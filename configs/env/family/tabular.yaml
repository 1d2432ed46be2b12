# @package _global_
# The tabular family's default radius (Garnet, toy-text, npz; every env file names its family
# here in its defaults). The paper's radius: at these envs' γ = 0.9 a horizon of 4.3 steps
# (docs/guides/choosing_R.md). R=... on the command line overrides it.
R: 0.15              # the uncertainty radius the policy is evaluated at (its worst-case J)
