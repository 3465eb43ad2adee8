# @package _global_
# Paper Fig. "cdf": CDF of the average rewards for N_i in {32, 64} x K in {4, 32} x P_t in {5, 30} W, I=2, M=8 (V.D).
# Sample = the average reward (eq. Prob:Stepsize1, over the whole run) of one channel realisation, i.e.
# the CDF is over channels of the online-mode runs; the band is the DKW 95 % band of the empirical CDF.
#   python -m ris_thz.figures only=[fig_cdf]
#   python -m ris_thz.figures -m +experiment=fig_cdf scale=paper hydra/launcher=slurm
# The claims of this figure are about the paper's learning dynamics: the paper's DDPG recipe (Table I,
# full action F and Phi_i) is used, not the project's default phases-only agent.
defaults:
  - override /agent: ddpg_paper

antennas: 8
hop: 2

figure:
  name: fig_cdf
  kind: cdf
  paper_ref: fig:cdf
  title: "CDF of the average rewards (I=2, M=8)"
  num_channels: 16
  panels:
    - label: "scenario=paper"
      overrides: [scenario=paper]
      curves:
        - {label: "N_i=32, K=4, P_t=5 W", method: drl, overrides: [ris_elements=32, users=4, tx_power_w=5]}
        - {label: "N_i=64, K=4, P_t=5 W", method: drl, overrides: [ris_elements=64, users=4, tx_power_w=5]}
        - {label: "N_i=32, K=32, P_t=5 W", method: drl, overrides: [ris_elements=32, users=32, tx_power_w=5]}
        - {label: "N_i=64, K=32, P_t=5 W", method: drl, overrides: [ris_elements=64, users=32, tx_power_w=5]}
        - {label: "N_i=32, K=4, P_t=30 W", method: drl, overrides: [ris_elements=32, users=4, tx_power_w=30]}
        - {label: "N_i=64, K=4, P_t=30 W", method: drl, overrides: [ris_elements=64, users=4, tx_power_w=30]}
        - {label: "N_i=32, K=32, P_t=30 W", method: drl, overrides: [ris_elements=32, users=32, tx_power_w=30]}
        - {label: "N_i=64, K=32, P_t=30 W", method: drl, overrides: [ris_elements=64, users=32, tx_power_w=30]}
  scales:
    smoke: [figure.num_channels=4]
    paper: [figure.num_channels=256]

hydra:
  sweeper:
    params:
      figure.part: range(0,8)
