# Algorithm 2: smoothed robust policy gradient (Theorem 5.1) with soft-min temperature sigma.
defaults:
  - rpg
  - _self_
name: srpg
train_sigma: ${sigma}    # Theorem 5.1's soft-min temperature, the run's sigma
