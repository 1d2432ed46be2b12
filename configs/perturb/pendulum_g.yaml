# Pendulum-v1, gravity (nominal 10 m/s^2): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=pendulum_g
env: Pendulum-v1
param: g
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
