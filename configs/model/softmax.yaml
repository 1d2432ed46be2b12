defaults:
  - model_schema
  - _self_
policy: softmax
critic: tabular
