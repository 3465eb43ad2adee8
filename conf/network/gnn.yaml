# Permutation-equivariant policy (ris_thz.agents.gnn): user nodes + one node per RIS, reads the raw channels.
defaults:
  - gnn_schema
  - _self_

name: gnn
kind: gnn
arch: gnn
hidden: 256
layers: 2
phase_head: both
activation: relu
layer_norm: true
refine_steps: 0
