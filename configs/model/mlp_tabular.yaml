# The MLP actor with a Q-table critic.
defaults:
  - mlp
  - _self_
critic: tabular
