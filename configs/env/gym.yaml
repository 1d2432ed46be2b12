# Any registered gymnasium id: python train.py env=gym env.name=<id>  (module:EnvId works too).
# A toy-text env with a model (unwrapped.P) is tabular; any other must have a settable
# unwrapped.state (classic-control style) and runs as a batch of single envs (slow path).
kind: gym           # the schema: garnet | toy_text | classic | gym | npz
name: ???           # the gymnasium id
gamma: 0.99
policy_hidden: [64, 64]
critic_hidden: [64, 64]
actor_lr: 0.001       # the actor-critic's Adam steps and actor batch for deep-RL envs, chosen
critic_lr: 0.001      # on CartPole at R=0.05 among {1e-2, 1e-3, 3e-4} x {512, 2048} and used
pairs: 2048           # unchanged on every other env of the family (docs/results.md)
td_restart: 0.0       # whole episodes: no state table, so no uniform mu for exploring starts
value_scale: auto     # the critic in the units of the returns (r/(1-γ) is ~100 here; an MLP starts near 0)
lr_schedule: linear   # the actor's step decays linearly to 0 over the budget (the final policy settles)
observation: index    # tabular envs only: index | features
kwargs: {}            # keyword arguments of gymnasium.make
