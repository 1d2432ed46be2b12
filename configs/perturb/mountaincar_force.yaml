# MountainCar-v0, the engine's force (nominal 0.001): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=mountaincar_force
env: MountainCar-v0
param: force
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
