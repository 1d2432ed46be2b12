# gymnasium's Taxi-v4, its exact model (unwrapped.P); nature may move the taxi to any state.
defaults:
  - env_schema
  - _self_
name: Taxi-v4
kwargs: {}
