# A tabular model from an .npz file: python train.py env=npz env.path=<run dir>/mdp.npz
# The format of a run's mdp.npz: P (n, A, n), rows summing to <= 1 (the rest terminates),
# r (n, A), rho (n,), optional gamma. The run's discount is the top-level gamma, which
# defaults to env.gamma, which defaults to the file's gamma (0.9 where the file has none):
# gamma=0.95 on the command line overrides the file.
defaults:
  - family/tabular       # the run's default R (configs/env/family/tabular.yaml)
  - _self_
kind: npz                # the schema that checks this file: garnet, toy_text, classic, gym or npz
family: tabular          # which per-family values the algorithm and model files apply (a tabular model)
name: npz                # the env's name in run directories and logs
path: mdp.npz            # the file, relative to the working directory (a run dir's own model by default)
gamma: ${npz_gamma:0.9}  # the discount: the file's own, or 0.9 where the file has none
