# The geometry where multi-hop RIS can beat one hop and no RIS: RIS 1 `ends_offset_m` (1 m) behind
# the BS, RIS I the same distance behind the user-cluster centre, both broadside to the BS-user axis and facing
# the link (I = 1: the RIS near the BS; I > 2: the middle RISs in between, offset like `chain`); RIS elements with
# their physical aperture (2 lambda)^2; the direct link as in the paper (unblocked). Users within 0.5 m of the
# cluster centre (the literal user_spread_m = 1 m would let users touch RIS I, where the per-element far-field
# formula diverges). Single user, LoS, N_i = 128, lambda/2 BS array: 1 Gbps ranges 882 / 1692 / 1881 m
# (no RIS / 1 / 2 hops; python -m ris_thz.experiments.calibrate prints the table).
defaults:
  - paper
  - _self_
name: paper_ends
element_model: aperture
placement: ends
ends_offset_m: 1.0
user_spread_m: 0.5
