defaults:
  - model_schema
  - _self_
policy: direct
critic: tabular
