# A deployed RIS network instead of the paper's chain (ris_thz.channel.network): a 20 m x 8 m room, the BS at
# x = 0 facing +x, R = 4 RISs on the side walls, users anywhere in the cell (2-20 m along the room, +-3.5 m
# across), a partition wall at x = 10 m with a 3 m doorway at its top end that blocks the BS's view of the users
# behind it; physical-aperture RIS elements as paper_aperture. Every pair of nodes that see each other has a
# link; each user gets its own route (solvers route_single, route, route_exhaustive).
defaults:
  - paper
  - _self_
name: paper_network
kind: network
element_model: aperture
user_layout: cell
cell_min_m: 2.0
cell_max_m: 20.0
user_spread_m: 3.5
network:
  layout: walls             # walls | grid | random | list | chain
  num_ris: 4                # R
  room_length_m: 20.0
  room_width_m: 8.0
  layout_seed: 0            # random only
  positions: []             # list only: [[x, y], ...] in m
  orientations_deg: []      # list only: each RIS normal, degrees from +x
  obstacles: [[10.0, -4.0, 10.0, 1.0]]  # wall segments [x1, y1, x2, y2] in m
  links: visible            # visible | chain (the paper's fixed chain through all R RISs)
  max_bounces: 2            # reflections per walk in the signal model
