# Any registered gymnasium id: python train.py env=gym env.name=<id>  (module:EnvId works too).
# A toy-text env with a model (unwrapped.P) is tabular; any other must have a settable
# unwrapped.state (classic-control style) and runs as a batch of single envs (slow path).
defaults:
  - family/discrete      # the run's default R (configs/env/family/discrete.yaml)
  - _self_
kind: gym                # the schema that checks this file: garnet, toy_text, classic, gym or npz
family: discrete         # which per-family values the algorithm and model files apply (env=gym_box: box)
name: ???                # the gymnasium id, required: env.name=<id>
gamma: 0.99              # the discount, the usual one of classic control
observation: index       # what the networks see on a tabular env: index (the state, one-hot) or features
kwargs: {}               # keyword arguments of gymnasium.make
