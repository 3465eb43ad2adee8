# DDPG (TorchRL DDPGLoss), our default recipe (measured, see docs/results.md): the task is a contextual bandit (an
# action does not change the channel), so gamma = 0; the actor outputs the RIS phases only and the env computes the
# precoder in closed form (env.phases_precoder); batched envs, a bigger minibatch. Every default is in ris_thz.agents.config.DDPGConfig; the preset adds only what a
# dataclass cannot say (the learning rates follow the top-level lr) and the network it trains.
defaults:
  - ddpg_schema
  - /network@_global_.network: small   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: ddpg
actor_lr: ${lr}
critic_lr: ${lr}
