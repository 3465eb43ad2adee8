# SLURM cluster (hydra-submitit-launcher, the launchers extra): the sweep becomes one job array, one task per
# sweep point, each on one GPU; the command is the laptop's with only the launcher key added:
#   python -m ris_thz.train -m hydra/launcher=slurm hydra.launcher.partition=gpu device=cuda \
#       budget=paper hop=1,2 users=4,32
#   python -m ris_thz.train -m hydra/launcher=slurm hydra.launcher.partition=gpu device=cuda +hpo=learner \
#       hydra.sweeper.n_jobs=8      # an Optuna search, 8 trials per array
# Adjust partition / account / qos to your cluster (hydra.launcher.account=..., hydra.launcher.qos=...);
# hydra.launcher.setup=["source .venv/bin/activate"] runs before the job. Logs and the pickled jobs go to
# <sweep dir>/.submitit/; a job that fails is recorded in its dir (failed.json) and the array goes on.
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
