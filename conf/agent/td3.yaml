# TD3 (Fujimoto, van Hoof, Meger 2018; TorchRL TD3Loss) on the DDPG recipe: twin critics (the smaller Q is the
# target), target policy smoothing, one actor + soft target update per policy_delay critic updates; DDPG's fields
# and defaults plus TD3's own, all in ris_thz.agents.config.TD3Config; the preset adds only what a dataclass
# cannot say (the learning rates follow the top-level lr) and the network it trains.
defaults:
  - td3_schema
  - /network@_global_.network: small   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: td3
actor_lr: ${lr}
critic_lr: ${lr}
