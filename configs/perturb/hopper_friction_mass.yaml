# Hopper-v5, M2TD3's 2-D uncertainty box (its Hopper 2_3_3 config; RRLS's TWO_DIM box for
# Hopper is the same): world friction 0.1-3.0 x torso mass 0.1-3.0 kg, absolute values in the
# units their sources use (the nominal values: floor friction 1.0, torso 3.67 kg).
# worldfriction is the floor's sliding friction (the geoms with the model's default
# friction); a contact's friction is the larger of its two geoms', and Hopper's body geoms
# set 0.9 (the foot 2.0), so below 0.9 it changes nothing and below 2.0 not the foot's
# contacts. hopper_friction_scale_mass moves every contact instead.
#   python -m robust_ac.tools.perturb run=<run dir> grid=hopper_friction_mass
#   (the returns alone; worst_case=true adds the worst-case J, one Monte-Carlo evaluation
#   per point)
env: Hopper-v5
scale: false
params:                          # [start, stop, num], numpy.linspace: both ends
  worldfriction: [0.1, 3.0, 11]
  torsomass: [0.1, 3.0, 11]
