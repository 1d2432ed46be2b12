# Ray: hydra-ray-launcher against a Ray cluster that is already running (pip install -e
# ".[ray]"). Start one, on this machine or on a cluster's head node:
#
#   ray start --head --num-cpus=8            # prints the address, e.g. 10.0.0.5:6379
#   RAY_ADDRESS=10.0.0.5:6379 python train.py -m algo=rpg,pg seed='range(0,20)' \
#       hydra/launcher=ray_cluster
#   python scripts/reproduce.py fig1 --launcher ray      (RAY_ADDRESS set as above)
#
# Without a cluster, hydra/launcher=ray (the plugin's own preset) starts a private local Ray
# instance for the sweep and stops it at the end.
#
# Every job is one Ray task with one CPU; each writes its run dir under hydra.sweep.dir, so the
# workers must share that file system (run on one machine, or on a shared mount). Failed jobs
# write error.txt and are listed at the end, as with the other launchers.
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,auto}   # auto: the cluster `ray start` started here
    # hydra-ray-launcher 1.2.2 sets object_store_memory=75 MB unless the key exists, and ray
    # (2.x) refuses it when connecting to a running cluster ("When connecting to an existing
    # cluster, object_store_memory must not be provided"): null keeps it out
    object_store_memory: null
  remote:
    num_cpus: 1           # one core per job (every run sets threads=1)
