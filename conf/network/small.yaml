# Small widths for tests and tiny problems (same layout as network=paper).
defaults:
  - mlp_schema
  - _self_

name: small
kind: mlp
actor_hidden: [128, 128]
critic_hidden: [128, 128]
batch_norm: true
actor_activation: relu
critic_activation: tanh
actor_output: tanh       # bounded reals; the env projects them onto tr(FF^H) = P_t and |theta| = 1
whiten_inputs: false     # the env whitens the observation already (env.normalization)
critic_action_layer: 1     # 1: action joins at the 2nd hidden layer (after batch norm) | 0: at the input
