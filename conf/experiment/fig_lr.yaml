# @package _global_
# Paper Fig. "rewardlr": average reward vs steps for learning rates 1e-2, 1e-3, 1e-4, 1e-5 (V.F);
# the system setting is the one of fig_power (M=8, I=2, N_i=64, K=4, P_t=10 W).
#   python -m ris_thz.figures only=[fig_lr]
#   python -m ris_thz.figures -m +experiment=fig_lr scale=paper hydra/launcher=slurm
# The claims of this figure are about the paper's learning dynamics: the paper's DDPG recipe (Table I,
# full action F and Phi_i) is used, not the project's default phases-only agent.
defaults:
  - override /agent: ddpg_paper

antennas: 8
hop: 2
ris_elements: 64
users: 4

figure:
  name: fig_lr
  kind: steps
  paper_ref: fig:rewardlr
  title: "Average reward vs steps for different learning rates (M=8, I=2, N_i=64, K=4)"
  num_channels: 16
  seeds: [0, 1]
  panels:
    - label: "scenario=paper"
      overrides: [scenario=paper]
      curves:
        - {label: "lr=1e-2", method: drl, overrides: [lr=1e-2]}
        - {label: "lr=1e-3", method: drl, overrides: [lr=1e-3]}
        - {label: "lr=1e-4", method: drl, overrides: [lr=1e-4]}
        - {label: "lr=1e-5", method: drl, overrides: [lr=1e-5]}
  scales:
    smoke: [figure.num_channels=4, "figure.seeds=[0]"]
    quick: [budget.episode_steps=80]
    paper: [figure.num_channels=1, "figure.seeds=[0,1,2]"]
  notes:
    - "agent.min_lr (the floor of the decayed learning rate) is lowered to 1e-6 so that lr=1e-5 is not clipped."

agent:
  min_lr: 1.0e-6

hydra:
  sweeper:
    params:
      figure.part: range(0,4)
