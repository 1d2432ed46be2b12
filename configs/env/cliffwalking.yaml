defaults:
  - env_schema
  - _self_
name: CliffWalking-v1
kwargs: {}
