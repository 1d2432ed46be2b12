# Acrobot-v1, the first link's length (nominal 1.0 m): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=acrobot_link_length_1
env: Acrobot-v1
param: link_length_1
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
