# SLURM: hydra-submitit-launcher's submitit_slurm, sized for this project's small CPU jobs
# (one core each: every run sets threads=1). Needs the plugin:  pip install -e ".[cluster]"
#
#   python train.py -m +experiment=fig5 hydra/launcher=slurm hydra.launcher.partition=cpu
#   python train.py -m algo=rpg,pg seed='range(0,10)' hydra/launcher=slurm \
#       hydra.launcher.partition=cpu hydra.launcher.timeout_min=30 hydra.launcher.array_parallelism=64
#   python scripts/reproduce.py all --launcher slurm   (add overrides in that script's sweeps)
#
# One sweep is one SLURM job array (sbatch --array=0-N%array_parallelism); each job writes its
# run dir under hydra.sweep.dir (on a file system the nodes share), error.txt when it fails,
# and the sweep's own process (keep it alive: tmux, or a small head job) waits for the array,
# then lists the failed jobs and exits 1 if there are any. submitit's own logs (sbatch script,
# stdout, stderr of every job) are in <sweep dir>/.submitit/<job id>/.
#
# The keys a cluster user sets (sbatch option in brackets):
defaults:
  - submitit_slurm

partition: null         # [--partition] the queue to submit to: REQUIRED on most clusters
timeout_min: 120        # [--time] minutes per job; the slowest full-budget job (RARL on Taxi)
                        # takes a few minutes on one core, so 120 leaves a wide margin
cpus_per_task: 1        # [--cpus-per-task] every run sets threads=1
mem_gb: 4               # [--mem] per job; a Garnet G(n, A) needs about 0.3 GB + 48 n² A bytes
array_parallelism: 256  # [--array ...%N] jobs of one sweep running at once
tasks_per_node: 1       # [--ntasks-per-node] one Python process per job
nodes: 1                # [--nodes]
account: null           # [--account] where the cluster bills by account
qos: null               # [--qos]
setup: null             # shell lines before the job, e.g. ["source .venv/bin/activate"]
additional_parameters: {}  # any other sbatch option, e.g. {mail-type: END, mail-user: me@x}
