# Ray-traced channels (Sionna RT, extra ris_thz[raytrace]: make install-raytrace): the paper's layout (BS ULA,
# RIS chain, user drops; hop, users, distance, ...) placed in a Sionna scene at raytrace.origin_m, every BS
# antenna, RIS element and user a point antenna, traced per hop (BS -> RIS 1, RIS i -> RIS i+1, RIS I -> users,
# BS -> users) into a channel-set file cached by config hash (runs/.cache/raytrace/<hash>.npz, or scenario.path).
# Isotropic elements (the paper's per-hop Friis); molecular absorption applied on every path's length.
# Materials: the scene's ITU-R P.2040-4 fits as Sionna RT 2.2 evaluates them (the street canyon's concrete, brick,
# marble, wood, glass are specified at 0.12 THz; metal only to 100 GHz: raytrace.materials=itu_clamped); the
# file's provenance lists the permittivities used. The first heldout_fraction of the drops are the held-out set.
name: raytraced
kind: raytraced
path: null                  # null: runs/.cache/raytrace/<config hash>.npz
num_hops: ${hop}
users: ${users}
antennas: ${antennas}
ris_elements: ${ris_elements}
ris_rows: null
tx_power_w: ${tx_power_w}
frequency_hz: 120.0e9
bandwidth_hz: 12.0e9
noise_psd_dbm_hz: -174.0
noise_figure_db: 0.0
distance_m: ${distance}
element_spacing_wl: 2.0
bs_spacing_wavelengths: 0.5
placement: chain
ris_offset_m: 2.0
ris_facing: bisector
user_spread_m: 1.0
absorption:
  model: kokkoniemi
channel_set:
  heldout_fraction: 0.25
raytrace:
  scene: simple_street_canyon   # a built-in Sionna RT scene, free_space, or a scene .xml
  origin_m: [0.0, 0.0, 1.5]     # scene coordinates of the layout's origin (the BS), m
  drops: 16                     # realisations (K users each, drawn by the user layout from drop_seed)
  drop_seed: 0
  max_depth: 2
  samples_per_src: 20000        # rays per transmitting point (2e5: the same paths in the street canyon, 14x the time)
  materials: itu                # itu: Sionna's ITU-R P.2040-4 fits (refused outside their range) | itu_clamped
phase_bits: ${oc.select:phase_bits,0}
ris_amplitude: ${oc.select:ris_amplitude,ideal}
dtype: complex64
