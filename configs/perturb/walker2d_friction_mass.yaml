# Walker2d-v5, M2TD3's 2-D uncertainty box (its Walker2d 2_4_5 config; RRLS's TWO_DIM box is
# the same): world friction 0.1-4.0 x torso mass 0.1-5.0 kg, absolute values (nominal: floor
# friction 0.7, torso 3.67 kg). As on Hopper, the body geoms set their own friction (0.9, the
# feet 1.9), so the floor's acts on a contact only above its body geom's.
#   python -m robust_ac.tools.perturb run=<run dir> grid=walker2d_friction_mass
#   (the returns alone; worst_case=true adds the worst-case J, one Monte-Carlo evaluation
#   per point)
env: Walker2d-v5
scale: false
params:                          # [start, stop, num], numpy.linspace: both ends
  worldfriction: [0.1, 4.0, 11]
  torsomass: [0.1, 5.0, 11]
