# The paper's MLP actor (15 hidden) with a Q-table critic: what robust_ac needs on Taxi, where
# the MLP critic leaves the actor on the "never pick up" plateau (score ~0.899 at R=0.1).
defaults:
  - model_schema
  - _self_
policy: mlp
critic: tabular
policy_hidden: [15]
activation: tanh
