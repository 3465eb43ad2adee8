# Input, two hidden layers with batch norm between them, output (paper Section IV.A); tanh in the critic.
defaults:
  - mlp_schema
  - _self_

name: paper
kind: mlp
actor_hidden: [512, 512]
critic_hidden: [512, 512]
batch_norm: true
actor_activation: relu
critic_activation: tanh
actor_output: tanh       # bounded reals; the env projects them onto tr(FF^H) = P_t and |theta| = 1
whiten_inputs: false     # the env whitens the observation already (env.normalization)
critic_action_layer: 1     # 1: action joins at the 2nd hidden layer (after batch norm) | 0: at the input
