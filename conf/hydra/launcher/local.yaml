# submitit on this machine (hydra-submitit-launcher): each job in its own process, logs under the sweep dir's
# .submitit/. Mostly a dry run of the cluster setup:
#   python -m ris_thz.train -m hydra/launcher=local budget=smoke seed=0,1
defaults:
  - submitit_local
timeout_min: 60
cpus_per_task: 1
gpus_per_node: 0
tasks_per_node: 1
nodes: 1
