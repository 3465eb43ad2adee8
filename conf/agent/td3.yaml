# TD3 (Fujimoto, van Hoof, Meger 2018) on the DDPG default recipe (conf/agent/ddpg.yaml): gamma = 0 (the task is
# a contextual bandit), the actor outputs the RIS phases only and the env computes the precoder in closed form.
# On top: twin critics (the smaller Q is the target), target policy smoothing, and one actor + soft target update
# per `policy_delay` critic updates (ris_thz/agents/td3.py; DDPG's training loop).
defaults:
  - td3_schema
  - /network@_global_.network: small   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: td3
algorithm: td3
gamma: 0.0
actor_lr: ${lr}
critic_lr: ${lr}
tau: 5.0e-3
lr_decay: 0.005
lr_decay_mode: per_episode
min_lr: 1.0e-5
buffer_size: 100000
batch_size: 256
target_update_interval: 1   # unused by TD3: targets move with the delayed actor step (policy_delay)
updates_per_batch: 1
exploration: gaussian
exploration_sigma_init: 0.3
exploration_sigma_end: 0.02
exploration_annealing_frames: 200000
grad_clip: 0.0
reward_scale: 1.0
eval_noise_sigma: 0.0
feasible_actions: false
actor_gradient: critic
num_qvalue_nets: 2    # twin critics (passed to TD3Loss explicitly)
policy_noise: 0.2     # target policy smoothing: N(0, 0.2^2) on the target actor's reals ...
noise_clip: 0.5       # ... clipped to +-0.5 (Fujimoto et al.'s values)
policy_delay: 2       # critic updates per actor (and target) update
env_overrides:
  action_mode: phases
  phases_precoder: auto   # zf_wf when K <= M, else rzf (resolved by ris_thz.train)
