# Channels read from a channel-set file (ris_thz.channel.io): written by `python -m ris_thz.channel.export`, by
# scenario=raytraced, or by any tool that follows the layout. scenario=file scenario.path=<file.npz>
# The sizes (hop, users, antennas, ris_elements) must be the file's; P_t and the RIS hardware come from here, the
# noise powers from the file. The first heldout_fraction of its realisations are the held-out (evaluation) set,
# training draws from the rest.
name: file
kind: file
path: null                  # the channel-set file, required
num_hops: ${hop}
users: ${users}
antennas: ${antennas}
ris_elements: ${ris_elements}
tx_power_w: ${tx_power_w}
bandwidth_hz: 12.0e9        # must be the file's (its noise powers are for this band)
channel_set:
  heldout_fraction: 0.25    # held-out share of the file's realisations (1: evaluate on all of them)
phase_bits: ${oc.select:phase_bits,0}              # RIS phase resolution b (0 = continuous, the paper)
ris_amplitude: ${oc.select:ris_amplitude,ideal}  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020)
dtype: complex64
