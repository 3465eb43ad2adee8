# Our default (measured, see docs/results.md): the task is a contextual bandit (an action does not
# change the channel), so gamma = 0; the actor outputs the RIS phases only and the env computes the precoder
# in closed form (env.phases_precoder, ZF + water-filling by default); batched envs, a bigger minibatch and
# several updates per env step.
defaults:
  - ddpg_schema
  - /network@_global_.network: small   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: ddpg
algorithm: ddpg
gamma: 0.0
actor_lr: ${lr}
critic_lr: ${lr}
tau: 5.0e-3
lr_decay: 0.005
lr_decay_mode: per_episode
min_lr: 1.0e-5
buffer_size: 100000
batch_size: 256
target_update_interval: 1
updates_per_batch: 1
exploration: gaussian
exploration_sigma_init: 0.3
exploration_sigma_end: 0.02
exploration_annealing_frames: 200000
grad_clip: 0.0
reward_scale: 1.0
eval_noise_sigma: 0.0   # noise on the actor during evaluation refinement (0 = deterministic policy)
compile: false          # torch.compile the update's critic / actor losses (torchrl sota ddpg's compile.compile); the first updates pay the compile
compile_mode: null      # torch.compile mode: null (default) | reduce-overhead (CUDA graphs on CUDA) | max-autotune | ...
env_overrides:
  action_mode: phases
  phases_precoder: auto   # zf_wf when K <= M, else rzf (resolved by ris_thz.train)
