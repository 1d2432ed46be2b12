# Hopper-v5: every geom's sliding friction times 0.1-3.0 (so every contact's friction moves
# by that factor; our choice, the numbers of M2TD3's world-friction range) x torso mass
# 0.1-3.0 kg (M2TD3's and RRLS's torso-mass range, absolute).
#   python -m robust_ac.tools.perturb run=<run dir> grid=hopper_friction_scale_mass
#   (the returns alone; worst_case=true adds the worst-case J, one Monte-Carlo evaluation
#   per point)
env: Hopper-v5
scale: false
params:                          # [start, stop, num], numpy.linspace: both ends
  friction_scale: [0.1, 3.0, 11]
  torsomass: [0.1, 3.0, 11]
