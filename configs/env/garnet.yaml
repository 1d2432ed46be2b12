# Garnet G(n_states, n_actions) (paper §7). env.seed picks the MDP; the run's seed is separate.
defaults:
  - family/tabular       # the run's default R (configs/env/family/tabular.yaml)
  - _self_
kind: garnet             # the schema that checks this file: garnet, toy_text, classic, gym or npz
family: tabular          # which per-family values the algorithm and model files apply (a tabular model)
name: garnet             # the env's name in run directories and logs
gamma: 0.9               # the discount (the paper states none; 0.9 is this project's choice)
n_states: 12             # the number of states
n_actions: 6             # the number of actions in every state
branching: null          # the successors per (s, a): null for dense kernels (the paper's), k for k random ones
reward: paper            # the rewards: paper (1 for a1 in s1 and for a2 elsewhere) or random (uniform on [0, 1))
seed: 0                  # the seed that draws the MDP, apart from the run's seed
terminal_prob: 0.0       # the probability that each (s, a) is drawn as terminating (0: no pair ends the episode)
