# @package _global_
# Paper Fig. "steps5dB": instant and average reward vs steps at P_t = 5, 20, 30 W; M=8, I=2, N_i=64, K=4 (V.D).
# Average reward = running mean over all steps so far (paper eq. Prob:Stepsize1).
#   python -m ris_thz.figures only=[fig_power]
#   python -m ris_thz.figures -m +experiment=fig_power scale=paper hydra/launcher=slurm
# The claims of this figure are about the paper's learning dynamics: the paper's DDPG recipe (Table I,
# full action F and Phi_i) is used, not the project's default phases-only agent.
defaults:
  - override /agent: ddpg_paper

antennas: 8
hop: 2
ris_elements: 64
users: 4

figure:
  name: fig_power
  kind: steps
  paper_ref: fig:steps5dB
  title: "Rewards vs steps at P_t = 5, 20, 30 W (M=8, I=2, N_i=64, K=4)"
  num_channels: 16
  seeds: [0, 1]
  panels:
    - label: "scenario=paper"
      overrides: [scenario=paper]
      curves:
        - {label: "P_t=5 W", method: drl, overrides: [tx_power_w=5]}
        - {label: "P_t=20 W", method: drl, overrides: [tx_power_w=20]}
        - {label: "P_t=30 W", method: drl, overrides: [tx_power_w=30]}
  scales:
    smoke: [figure.num_channels=4, "figure.seeds=[0]"]
    quick: [budget.episode_steps=80]
    paper: [figure.num_channels=1, "figure.seeds=[0,1,2]"]

hydra:
  sweeper:
    params:
      figure.part: range(0,3)
