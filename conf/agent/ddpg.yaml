# DDPG with the paper's Table I values.
name: ddpg
gamma: 0.99          # beta
actor_lr: ${lr}      # mu_a
critic_lr: ${lr}     # mu_c
tau_actor: 1.0e-3    # tau_a
tau_critic: 1.0e-3   # tau_c
lr_decay: 0.005      # lambda_a = lambda_c (interpretation: lr_decay_mode)
lr_decay_mode: per_episode
buffer_size: 100000  # D
batch_size: 16       # W
target_update_interval: 1  # U
