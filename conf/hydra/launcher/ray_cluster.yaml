# A running Ray cluster (hydra-ray-launcher, the ray extra): each job a Ray task on it. hydra/launcher=ray (the
# plugin's own config) starts a local Ray instance instead. Start the head with `ray start --head`, then:
#   python -m ris_thz.train -m hydra/launcher=ray_cluster hydra.launcher.ray.init.address=<head>:6379 seed=0,1,2,3
# The plugin always passes object_store_memory to ray.init, which Ray refuses when it connects to a cluster:
# null here drops it. +hydra.launcher.ray.remote.num_gpus=1 with device=cuda puts each job on a GPU.
defaults:
  - ray
ray:
  init:
    address: auto
    object_store_memory: null
  remote:
    num_cpus: 1
