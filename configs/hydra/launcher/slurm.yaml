# SLURM launcher for sweeps on a cluster: hydra-submitit-launcher's submitit_slurm with
# settings for this project's small CPU jobs (one core each: threads=1 in every run).
# Needs the plugin:  pip install -e ".[cluster]"
# Use:  python train.py -m +experiment=fig5 hydra/launcher=slurm hydra.launcher.partition=cpu
#       python scripts/reproduce.py all --launcher slurm
defaults:
  - submitit_slurm

timeout_min: 120        # per job; the slowest full-budget job (RARL on Taxi) takes minutes
cpus_per_task: 1        # every run sets threads=1
tasks_per_node: 1
mem_gb: 4
nodes: 1
partition: null         # set your cluster's partition: hydra.launcher.partition=...
array_parallelism: 256  # jobs of one sweep running at once
setup: null             # e.g. ["source .venv/bin/activate"]
