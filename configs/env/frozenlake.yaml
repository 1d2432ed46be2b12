defaults:
  - env_schema
  - _self_
name: FrozenLake-v1
kwargs: {}
