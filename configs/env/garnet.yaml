# Garnet G(n_states, n_actions) (paper §7). env.seed picks the MDP; the run's seed is separate.
defaults:
  - env_schema
  - _self_
name: garnet
n_states: 12
n_actions: 6
branching: null   # null: dense kernels, as the paper; k: k random successors per (s, a)
reward: paper     # paper: 1 for a1 in s1 or a2 elsewhere; random: uniform [0, 1) rewards
seed: 0
