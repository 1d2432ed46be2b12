# MountainCar-v0, gravity (nominal 0.0025): 0.5x to 2x the run's value.
#   python -m robust_ac.tools.perturb run=<run dir> grid=mountaincar_gravity
env: MountainCar-v0
param: gravity
scale: true                # factors of the run's own (trained) value; 0.5-2x as in the literature
linspace: [0.5, 2.0, 16]   # [start, stop, num], numpy.linspace: both ends, steps of 0.1
