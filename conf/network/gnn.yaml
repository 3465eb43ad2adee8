# Permutation-equivariant policy (ris_thz.agents.gnn): user nodes + one node per RIS, reads the raw channels.
defaults:
  - gnn_schema
  - _self_

name: gnn
kind: gnn
arch: gnn
hidden: 128
layers: 2
phase_head: both
activation: relu
layer_norm: true
refine_steps: 3         # unrolled alignment steps after the heads (0 = pure one-pass network)
user_chains: 5          # per-user alignment rounds whose gains steer the user selection (S3: 84 % -> 95 % of AO)
rate_steps: 5           # unrolled sum-rate ascent steps at the end (serve several users where that pays)
select_best: true       # at inference keep the best of its phases and the strongest user chains (wmmse3 sum rate; K=32: 0.89 -> 0.99 of align)
select_chains: 8        # how many chains (highest single-user gain first) compete with select_best
