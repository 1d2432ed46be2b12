# Vanilla actor-critic: Algorithm 4 at train_R = 0, where robust TD is plain TD
# (target r + γQ(s',a')) and the D term vanishes. Everything else as robust_ac.yaml.
defaults:
  - robust_ac
  - _self_
name: ac
train_R: 0.0             # vanilla: trains against the nominal model (evaluated at the run R)
