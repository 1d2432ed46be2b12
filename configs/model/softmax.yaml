# Tabular softmax policy and a Q table.
defaults:
  - mlp
  - _self_
policy: softmax
critic: tabular
