# paper_ends plus a receiver-side loss `extra_loss_db` on every path into a user (equivalent to a noise figure
# higher by the same dB), the loss that the paper's 1-20 m coverage axis implies but its stated budget (10 W,
# 0 dB noise figure, 0.12 THz) does not contain. Fitted once:
#   python -m ris_thz.experiments.calibrate --write
# = least squares in log10 distance of the single-user LoS 1 Gbps crossings (no RIS, 1 hop, 2 hops; N_i = 128,
# M = 8) to the paper-implied targets 20 / 1.5, 20 / 1.14 and 20 m (two hops at the axis end, the paper's
# +50 % and +14 % ratios), subject to every crossing <= 20 m (binding). Result: no RIS 8.1 m
# (target 13.3, -39 %), 1 hop 17.8 m (17.5, +2 %), 2 hops 20.0 m (20.0). REPORT.md reprints them.
defaults:
  - paper_ends
  - _self_
name: paper_calibrated
extra_loss_db: 42.24   # fitted by `python -m ris_thz.experiments.calibrate --write` (see the header)
