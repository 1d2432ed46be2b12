# Hopper-v5, the thigh's mass 0.1-4.0 kg (the third axis of M2TD3's and RRLS's 3-D Hopper
# box; nominal 4.06 kg), absolute values.
#   python -m robust_ac.tools.perturb run=<run dir> grid=hopper_thighmass
env: Hopper-v5
param: thighmass
scale: false
linspace: [0.1, 4.0, 14]   # [start, stop, num], numpy.linspace: both ends, steps of 0.3
