# The paper's scenario (Section V.A): M=8 BS ULA, RISs of N_i elements at 2 lambda, 0.12 THz, 12 GHz, 10 W,
# per-hop Friis with isotropic elements, Rician K_H = K_g = K_w = 1, RISs in a chain between BS and users.
# Sizes and distance come from the top-level keys (hop, users, antennas, ...) so `hop=1 users=32` works.
name: paper
kind: geometric
num_hops: ${hop}
users: ${users}
antennas: ${antennas}
ris_elements: ${ris_elements}
ris_rows: null              # most square UPA (64 -> 8x8, 128 -> 8x16)
tx_power_w: ${tx_power_w}
frequency_hz: 120.0e9
bandwidth_hz: 12.0e9
noise_psd_dbm_hz: -174.0
noise_figure_db: 0.0        # the paper gives none
distance_m: ${distance}
element_spacing_wl: 2.0     # RIS element spacing (paper: 2 lambda)
bs_spacing_wavelengths: 0.5 # BS ULA spacing (paper: not stated; lambda/2; 2.0 = the former shared 2 lambda)
element_model: isotropic
placement: chain
ris_offset_m: 2.0
ends_offset_m: 1.0          # placement=ends only
ris_facing: bisector
user_spread_m: 1.0
user_positions: per_sample
direct_blockage_db: 0.0
blockage_probability: 0.0
extra_loss_db: 0.0          # receiver-side loss on every path (paper_calibrated fits it)
rician_k_h: ${rician_k}
rician_k_g: ${rician_k}
rician_k_w: ${rician_k}
small_scale: rician
wavefront: spherical
absorption:
  model: kokkoniemi
  temperature_k: 296.0
  relative_humidity: 50.0
  pressure_hpa: 1013.25
phase_bits: ${oc.select:phase_bits,0}              # RIS phase resolution b (0 = continuous, the paper)
ris_amplitude: ${oc.select:ris_amplitude,ideal}  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020)
subcarriers: ${oc.select:subcarriers,1}  # S OFDM subcarriers (1 = narrowband; geometric only, ris_thz.channel.wideband)
ris_ttd: ${oc.select:ris_ttd,false}       # true-time-delay RIS elements (subcarriers > 1): the phase scales with f_s / f_c
dtype: complex64
