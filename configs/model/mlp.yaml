defaults:
  - model_schema
  - _self_
policy: mlp
critic: mlp
policy_hidden: [15]
critic_hidden: [20]
activation: tanh
