# PPO: robust PPO at train_R = 0, where robust GAE is GAE and there is no D term.
defaults:
  - robust_ppo
  - _self_
name: ppo
train_R: 0.0             # vanilla: trains against the nominal model (evaluated at the run R)
