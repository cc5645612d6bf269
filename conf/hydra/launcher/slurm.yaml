# @package hydra.launcher
# A SLURM cluster through submitit (hydra-submitit-launcher, installed with the package):
#   python -m mpo_lightning.train -m hydra/launcher=slurm fold=0..9 \
#       hydra.launcher.partition=gpu hydra.launcher.timeout_min=240
defaults:
  - submitit_slurm
partition: ${oc.env:SLURM_PARTITION,gpu}
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 32
timeout_min: 240
array_parallelism: 10
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
