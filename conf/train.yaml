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

# The short keys (hop, users, antennas, ris_elements, tx_power_w, rician_k, distance, lr, seed, device, csi_nmse,
# phase_bits, ris_amplitude, subcarriers, ris_ttd) and their defaults: ris_thz.config.PaperKnobs, for every app.
distance_range: null  # [lo, hi] m: train on fresh channels spread over the cell, e.g. [2,20] (evaluate checkpoint=... distances=[...])
users_range: null     # [lo, hi]: K drawn per update (agent=sumrate network=gnn; the policy runs at any K), e.g. [2,16]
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
