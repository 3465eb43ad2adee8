# @package _global_
# Huang et al. 2020 (IEEE JSAC, "Reconfigurable intelligent surface assisted multiuser MISO systems exploiting
# deep reinforcement learning"), the single-hop predecessor of this paper: one RIS (I = 1), M = N = K = 4,
# H and g i.i.d. CN(0, 1), NO direct BS-user link (w = 0), sigma^2 = 1.
#   scenario.snr_db = P / sigma^2 in dB (P_t = 10^(snr_db / 10) W with sigma^2 = 1; 30 dB -> P_t = 1000 W).
# The public peer implementation (baturaysaglam/RIS-MISO-Deep-Reinforcement-Learning) uses P = 30 dB and
# sigma^2 = 0.01 but puts (K - 1) sigma^2 in its SINR denominator: scenario.snr_db=45.23 is that ratio
# (1000 / 0.03). Its RIS is not unit modulus (its normalisation leaves |theta_n| ~ 0.25); here |theta_n| = 1.
#   python -m ris_thz.train +experiment=huang2020 agent=ddpg_paper [scenario.snr_db=20]
defaults:
  - override /scenario: iid
hop: 1
users: 4
antennas: 4
ris_elements: 4
scenario:
  name: huang2020
  direct_link: false
  snr_db: 30.0
