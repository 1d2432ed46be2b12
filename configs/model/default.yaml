# null classes: each algorithm's own default (rpg/srpg/pg/srac: direct; robust_ac/ac: mlp)
defaults:
  - model_schema
  - _self_
policy: null
critic: null
policy_hidden: [15]   # the paper's actor: one hidden layer of 15
critic_hidden: [20]   # the paper's critic: one hidden layer of 20
activation: tanh
