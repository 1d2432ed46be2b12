# Any registered gymnasium id: python train.py env=gym env.name=<id>  (module:EnvId works too).
# A toy-text env with a model (unwrapped.P) is tabular; any other must have a settable
# unwrapped.state (classic-control style) and runs as a batch of single envs (slow path).
kind: gym           # the schema: garnet | toy_text | classic | gym | npz
name: ???           # the gymnasium id
gamma: 0.99
policy_hidden: [64, 64]
critic_hidden: [64, 64]
observation: index    # tabular envs only: index | features
kwargs: {}            # keyword arguments of gymnasium.make
