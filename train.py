"""Train a robust (or vanilla) policy: ``python train.py env=garnet R=0.15``.

A thin wrapper around ``robust_ac.trainer.train``; see ``configs/`` and
docs/reference/configuration.md.
"""

from robust_ac.tools.train import main

if __name__ == "__main__":
    main()
