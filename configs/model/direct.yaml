# Direct parameterisation (π = θ in the product of simplices, projected) and a Q table.
defaults:
  - mlp
  - _self_
policy: direct
critic: tabular
