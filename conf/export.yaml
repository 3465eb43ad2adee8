# python -m ris_thz.channel.export scenario=paper_aperture hop=2 users=4 num_channels=64 out=runs/channels/s2.npz
# Any scenario's channels into a channel-set file (ris_thz.channel.io); read back with scenario=file scenario.path=<out>.
defaults:
  - export_schema
  - scenario: paper_aperture
  - override hydra/job_logging: disabled  # the app writes the one file `out`, no Hydra run dir or log
  - override hydra/hydra_logging: disabled
  - _self_

hop: 2
users: 4
antennas: 8
ris_elements: 64
tx_power_w: 10.0
rician_k: 1.0
distance: 10.0
seed: 1234        # evaluate's held-out seed: the file holds the channels evaluate draws at this seed
device: cpu
phase_bits: 0
ris_amplitude: ideal
num_channels: 256
out: null         # the file to write (.npz), required

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
