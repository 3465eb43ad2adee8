# python -m ris_thz.evaluate scenario=paper hop=1 schemes=[zf_no_ris,method2,ao,rcg] distances=[5,10,15]
defaults:
  - evaluate_schema
  - scenario: paper_aperture   # as `make train`; scenario=paper: the literal reading
  - override hydra/help: evaluate  # --help: the preset groups and the short keys (make docs writes it)
  - _self_

# The short keys (hop, users, ...) and their defaults: ris_thz.config.PaperKnobs, as for train (a checkpoint=
# run needs its own sizes: pass the training run's hop, users, ...).
seed: 1234        # held-out channel seed (training uses `seed`)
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
