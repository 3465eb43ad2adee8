# SLURM cluster (hydra-submitit-launcher): one job per sweep point, each on one GPU.
#   python -m ris_thz.train -m hydra/launcher=slurm hydra.launcher.partition=gpu device=cuda \
#       budget=paper hop=1,2 users=4,32
# Adjust partition / account / qos to your cluster (hydra.launcher.account=..., hydra.launcher.qos=...).
defaults:
  - submitit_slurm
timeout_min: 1440
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
nodes: 1
mem_gb: 32
partition: null
array_parallelism: 64
