# The paper's isotropic-element scenario with every direct BS-user link blocked (w_k = 0): all power must go
# through the RIS chain, which isolates the multi-hop effect the paper's figures study.
defaults:
  - paper
  - _self_
name: paper_blocked
blockage_probability: 1.0
