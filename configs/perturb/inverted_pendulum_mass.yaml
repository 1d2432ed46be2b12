# InvertedPendulum-v5, M2TD3's 2-D uncertainty box (its InvertedPendulum 2_31_11 config):
# pole mass 1-31 kg x cart mass 1-11 kg, absolute values (nominal: pole 5.02, cart 10.47 kg).
#   python -m robust_ac.tools.perturb run=<run dir> grid=inverted_pendulum_mass
#   (the returns alone; worst_case=true adds the worst-case J, one Monte-Carlo evaluation
#   per point)
env: InvertedPendulum-v5
scale: false
params:                          # [start, stop, num], numpy.linspace: both ends
  polemass: [1.0, 31.0, 11]
  cartmass: [1.0, 11.0, 11]
