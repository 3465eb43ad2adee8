# @package _global_
# Beyond the paper: wideband THz. S OFDM subcarriers across the bandwidth around 0.12 THz, every
# phase / spreading / absorption per subcarrier; a frequency-flat RIS designed at f_c (what the paper's
# narrowband model assumes) against the wideband AO (phases on the band rate), the true-time-delay RIS (the
# squint-free bound of the centre design) and per-subcarrier phases (a frequency-selective RIS: the upper bound).
# Throughput at 10 m and the 1 Gbps coverage range vs bandwidth (1-24 GHz), throughput vs N_i at 12 GHz.
#   python -m ris_thz.figures only=[fig_wideband]
# The default chain geometry faces each RIS along the bisector of its neighbours (a specular mirror for the user
# cluster centre): there a flat RIS hardly squints. The `ends` panels tilt the RIS by 20 degrees, so that it must
# steer by ~40 degrees, the regime where the beam squints.
antennas: 8
hop: 1
ris_elements: 128
users: 4

figure:
  name: fig_wideband
  kind: wideband
  paper_ref: "beyond the paper: the 12 GHz narrowband assumption"
  title: "Wideband THz: flat RIS at f_c vs wideband AO vs TTD RIS vs per-subcarrier phases vs learned GNN (I=1, K=4, M=8)"
  num_channels: 3
  threshold_gbps: 1.0
  solver_options:
    ao: {restarts: 2}
    per_subcarrier: {restarts: 2, patience: 3}   # the bound's AO on every subcarrier row (paper scale: converged)
  wideband:
    bandwidths_ghz: [1.0, 3.0, 6.0, 12.0, 24.0]
    subcarriers: 8
    distances: [10.0, 250.0, 500.0, 1000.0, 2000.0]
    ref_distance: 10.0
    ref_bandwidth_ghz: 12.0
    ris_elements: []            # the N_i sweep (at ref_bandwidth_ghz, ref_distance): the panels that ask for it
    wideband_iters: 10
    wmmse_iters: 30
    extra_starts: []            # subcarriers whose narrowband AO also starts the wideband AO (paper: two more)
  notes:
    - "OFDM convention: P_t / S per subcarrier against sigma^2 / S (thermal noise of B / S): the SINRs of P_t against sigma^2, so a flat channel gives the narrowband rate for any S; rate = mean over subcarriers, throughput = bandwidth x rate"
    - "delay spread 0 (one NLoS tap): the NLoS part is flat up to its LoS delay, so the losses here are beam squint of the LoS geometry; scenario.delay_spread_s adds frequency-selective NLoS taps"
    - "learned policy (ends panels): the critic-free GNN (agent=sumrate) trained on the wideband reward (band rate of its frequency-flat phases, OFDM wmmse3 precoders per subcarrier) at 12 GHz and 10 m, observing the centre subcarrier; its single action (one forward pass) on every point's channels"
  policy:                       # method=policy curves: trained at ref_bandwidth_ghz / ref_distance, S = wideband.subcarriers
    overrides: [agent=sumrate, network=gnn, env.normalization=none]
    scales:
      smoke: [num_envs=4, budget.episodes=1, budget.episode_steps=2, network.hidden=16, network.refine_steps=0, network.rate_steps=0,
              network.user_chains=0, network.select_best=false]
      quick: [num_envs=32, budget.episodes=1, budget.episode_steps=25]
      paper: [num_envs=64, budget.episodes=3, budget.episode_steps=100]
  panels:
    - label: "chain (paper_aperture), N_i=128"
      overrides: [scenario=paper_aperture, ris_elements=128, "figure.wideband.distances=[5.0,10.0,20.0,40.0]"]
      curves: &designs
        - {label: "flat RIS, AO at f_c (narrowband design)", method: center}
        - {label: "flat RIS, AO at f_c, one shared precoder", method: center_shared}
        - {label: "flat RIS, wideband AO", method: wideband}
        - {label: "TTD RIS (centre design, squint-free)", method: ttd}
        - {label: "per-subcarrier phases (bound)", method: per_subcarrier}
    - label: "ends, RIS tilted 20 deg, N_i=64"
      overrides: [scenario=paper_aperture, scenario.placement=ends, scenario.ris_tilt_deg=20.0, ris_elements=64]
      curves: &learned
        - {label: "flat RIS, AO at f_c (narrowband design)", method: center}
        - {label: "flat RIS, AO at f_c, one shared precoder", method: center_shared}
        - {label: "flat RIS, wideband AO", method: wideband}
        - {label: "TTD RIS (centre design, squint-free)", method: ttd}
        - {label: "per-subcarrier phases (bound)", method: per_subcarrier}
        - {label: "learned GNN on the band rate, single action", method: policy}
    - label: "ends, RIS tilted 20 deg, N_i=128"
      overrides: [scenario=paper_aperture, scenario.placement=ends, scenario.ris_tilt_deg=20.0, ris_elements=128,
                  "figure.wideband.ris_elements=[4,16,64]"]
      curves: *learned
  scales:
    smoke: [figure.num_channels=2, figure.wideband.subcarriers=4, "figure.wideband.bandwidths_ghz=[1.0,12.0,24.0]",
            figure.wideband.wideband_iters=3, figure.wideband.wmmse_iters=10]
    paper: [figure.num_channels=32, figure.wideband.subcarriers=16, figure.wideband.wideband_iters=30,
            "figure.wideband.extra_starts=[4,12]",
            "figure.solver_options.ao.restarts=8", "figure.solver_options.per_subcarrier.restarts=4",
            "figure.solver_options.per_subcarrier.patience=10"]

hydra:
  sweeper:
    params:
      figure.part: range(0,17)
