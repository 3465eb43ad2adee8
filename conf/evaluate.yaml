# python -m ris_thz.evaluate scenario=paper hop=1 schemes=[zf_no_ris,method2,ao,rcg] distances=[5,10,15]
defaults:
  - evaluate_schema
  - scenario: paper_aperture   # as `make train`; scenario=paper: the literal reading
  - override hydra/help: evaluate  # --help: the preset groups and the short keys (make docs writes it)
  - _self_

hop: 2            # I, as `make train` (a checkpoint= run needs its own sizes)
users: 4
antennas: 8
ris_elements: 64
tx_power_w: 10.0
rician_k: 1.0
distance: 10.0
seed: 1234        # held-out channel seed (training uses `seed`)
device: cpu
csi_nmse: 0.0     # CSI error NMSE, linear (0 = perfect CSI; 0.01 = -20 dB); csi.model=gaussian|cascaded
phase_bits: 0     # b-bit RIS phases (0 = continuous, the paper); scenario.phase_bits
ris_amplitude: ideal  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020); scenario.ris_beta_min / _phi_rad / _alpha
num_channels: 256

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
    dir: runs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}${prefix_nonempty:${hydra.job.override_dirname}}
  sweep:
    dir: runs/multirun/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}${prefix_nonempty:${hydra.job.override_dirname}}  # <n>_<overrides>, long lists cut + hashed
