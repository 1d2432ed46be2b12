# CartPole-v1, the pole's half-length (nominal 0.5 m): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=cartpole_length
env: CartPole-v1
param: length
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
