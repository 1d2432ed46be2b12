# Pendulum-v1, the mass (nominal 1.0 kg): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=pendulum_m
env: Pendulum-v1
param: m
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
