# The paper's recipe (Table I, Algorithm 1): full action (F and every Phi_i, D_a = 2MK + 2 sum N_i),
# beta = 0.99, W = 16, one update and one soft target update (U = 1) per env step.
# mu^(t) = lambda mu^(t-1) is read as mu <- (1 - lambda) mu per episode (see AgentConfig.lr_decay_mode).
defaults:
  - ddpg_schema
  - /network@_global_.network: small   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: ddpg_paper
algorithm: ddpg
gamma: 0.99          # beta
actor_lr: ${lr}      # mu_a
critic_lr: ${lr}     # mu_c
tau: 1.0e-3          # tau_a = tau_c
lr_decay: 0.005      # lambda_a = lambda_c
lr_decay_mode: per_episode
min_lr: 1.0e-5
buffer_size: 100000  # D
batch_size: 16       # W
target_update_interval: 1  # U
updates_per_batch: 1
exploration: gaussian
exploration_sigma_init: 0.2
exploration_sigma_end: 0.01
exploration_annealing_frames: 100000
grad_clip: 0.0
reward_scale: 1.0
eval_noise_sigma: 0.0   # noise on the actor during evaluation refinement (0 = deterministic policy)
compile: false          # torch.compile the update's critic / actor losses (torchrl sota ddpg's compile.compile); the first updates pay the compile
compile_mode: null      # torch.compile mode: null (default) | reduce-overhead (CUDA graphs on CUDA) | max-autotune | ...
env_overrides:
  action_mode: full
