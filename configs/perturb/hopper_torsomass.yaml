# Hopper-v5, the torso's mass 0.1-3.0 kg (M2TD3's and RRLS's range; nominal 3.67 kg),
# absolute values.
#   python -m robust_ac.tools.perturb run=<run dir> grid=hopper_torsomass
env: Hopper-v5
param: torsomass
scale: false
linspace: [0.1, 3.0, 11]   # [start, stop, num], numpy.linspace: both ends, steps of 0.29
