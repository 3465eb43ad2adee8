# @package _global_
# The single-hop DRL literature setting: M = N = K = 4, I = 1, every link CN(0, 1), P / sigma^2 = 30 dB.
defaults:
  - override /scenario: iid
hop: 1
users: 4
antennas: 4
ris_elements: 4
