# HalfCheetah-v5, M2TD3's 2-D uncertainty box (its HalfCheetah 2_4_7 config; RRLS's TWO_DIM
# box is the same): world friction 0.1-4.0 x torso mass 0.1-7.0 kg, absolute values (nominal:
# friction 0.4, every geom takes the default's; torso 6.25 kg).
#   python -m robust_ac.tools.perturb run=<run dir> grid=halfcheetah_friction_mass
#   (the returns alone; worst_case=true adds the worst-case J, one Monte-Carlo evaluation
#   per point)
env: HalfCheetah-v5
scale: false
params:                          # [start, stop, num], numpy.linspace: both ends
  worldfriction: [0.1, 4.0, 11]
  torsomass: [0.1, 7.0, 11]
