# Vanilla policy gradient: the rpg code with training robustness 0 (still evaluated at R).
defaults:
  - rpg
  - _self_
name: pg
train_R: 0.0             # vanilla: trains against the nominal model only
