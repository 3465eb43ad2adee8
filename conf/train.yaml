# python -m ris_thz.train [hop=2 users=32 ...]   — defaults below, short keys are the paper's symbols.
defaults:
  - train_schema
  - scenario: paper_aperture   # the RIS carries the link here (aperture elements, blocked direct path); scenario=paper: the literal reading
  - env: default
  - agent: sumrate      # the learner that measures best held-out (docs/results.md); agent=ddpg / ddpg_paper: the paper's DRL
  # network: each agent preset brings its own (sumrate: gnn; ddpg / ddpg_paper / td3: small, 128 x 128); network=paper (512) for budget=paper
  - budget: quick
  - logger: csv
  - override hydra/help: train  # --help: the preset groups and the short keys (make docs writes it)
  - _self_

hop: 2            # I
users: 4          # K
antennas: 8       # M
ris_elements: 64  # N_i
tx_power_w: 10.0  # P_t [W]
rician_k: 1.0     # K_H = K_g = K_w
distance: 10.0    # d [m] (the held-out evaluation distance)
distance_range: null  # [lo, hi] m: train on fresh channels spread over the cell, e.g. [2,20] (evaluate checkpoint=... distances=[...])
users_range: null     # [lo, hi]: K drawn per update (agent=sumrate network=gnn; the policy runs at any K), e.g. [2,16]
lr: 1.0e-3        # mu_a = mu_c
seed: 0
device: cpu
csi_nmse: 0.0     # CSI error NMSE, linear (0 = perfect CSI; 0.01 = -20 dB); csi.model=gaussian|cascaded
phase_bits: 0     # b-bit RIS phases (0 = continuous, the paper); scenario.phase_bits
ris_amplitude: ideal  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020); scenario.ris_beta_min / _phi_rad / _alpha
mode: heldout
num_envs: null    # B: null -> 64 (heldout; agent=sumrate: 256 // K in [8, 64]) or budget.eval_channels (online: env b serves channel b)
objective: ratio  # returned to a Hydra sweeper: ratio (single action / best classical) | rate | policy_plus_ao

hydra:
  callbacks:
    sweep_summary:  # multirun: sweep_summary.csv / .json in the sweep dir (ris_thz/sweep.py)
      _target_: ris_thz.sweep.SweepSummary
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, out_dir, checkpoint, device]
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}${prefix_nonempty:${hydra.job.override_dirname}}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}${prefix_nonempty:${hydra.job.override_dirname}}  # <n>_<overrides>, long lists cut + hashed
