# @package _global_
# Beyond the paper: the cost of practical RIS hardware and of imperfect CSI (not a figure of the paper).
#   python -m ris_thz.figures only=[fig_hardware]
# Panel 1: sum rate vs the RIS phase resolution b in {1, 2, 3, inf} (phase_bits=b; inf = phase_bits=0, the paper's
#   continuous phases) for AO (exact discrete element steps), RCG (continuous ascent, then quantised), RCG + 20
#   discrete AO sweeps, ZF-WF at theta = 1 (a level of every grid: flat by construction) and the learned policy
#   (agent=sumrate network=gnn, trained at that b: the env quantises, the gradient passes the quantiser straight
#   through). Panel 2: sum rate vs the CSI NMSE (csi_nmse, linear; -30 .. 0 dB) for the same families, every
#   scheme designs on the estimate and is scored on the true channels (ris_thz.channel.csi).
# Both panels are "sweep" panels (x_key): one distance (10 m), x = the curve label's value of x_key; REPORT rows:
# the measured dB lost per b next to 10 log10 sinc^2(pi / 2^b) (Wu & Zhang, IEEE TCOM 2020).
antennas: 8
users: 4
ris_elements: 64
hop: 1

figure:
  name: fig_hardware
  kind: distance
  paper_ref: "beyond the paper: RIS hardware and CSI error"
  title: "Sum rate vs RIS phase bits and vs CSI NMSE (paper_aperture, I=1, M=8, N_i=64, K=4, d=10 m)"
  distances: [10]
  num_channels: 8
  policy:
    distance: 10
    overrides: [agent=sumrate, network=gnn, env.observation=cascaded, env.normalization=none]
    scales:
      smoke: [num_envs=4, budget.episodes=1, budget.episode_steps=2, network.hidden=16, network.refine_steps=0, network.rate_steps=0,
              network.user_chains=0, network.select_best=false]
      quick: [num_envs=16, budget.episodes=1, budget.episode_steps=12]
      paper: [num_envs=128, budget.episodes=3, budget.episode_steps=100]
  solver_options:
    ao: {restarts: 2, max_iters: 30}
    rcg: {restarts: 2, max_iters: 50, polish_iters: 10}           # quick: ~2-5 s per curve on 2 cores
    rcg_discrete: {restarts: 2, max_iters: 50, polish_iters: 10}
  panels:
    - label: "phase bits b (scenario=paper_aperture)"
      x_key: b
      overrides: [scenario=paper_aperture]
      curves:
        - {label: "AO, b=1", method: ao, overrides: [phase_bits=1]}
        - {label: "AO, b=2", method: ao, overrides: [phase_bits=2]}
        - {label: "AO, b=3", method: ao, overrides: [phase_bits=3]}
        - {label: "AO, b=inf", method: ao, overrides: [phase_bits=0]}
        - {label: "RCG, b=1", method: rcg, overrides: [phase_bits=1]}
        - {label: "RCG, b=2", method: rcg, overrides: [phase_bits=2]}
        - {label: "RCG, b=3", method: rcg, overrides: [phase_bits=3]}
        - {label: "RCG, b=inf", method: rcg, overrides: [phase_bits=0]}
        - {label: "RCG+discrete, b=1", method: rcg_discrete, overrides: [phase_bits=1]}
        - {label: "RCG+discrete, b=2", method: rcg_discrete, overrides: [phase_bits=2]}
        - {label: "RCG+discrete, b=3", method: rcg_discrete, overrides: [phase_bits=3]}
        - {label: "RCG+discrete, b=inf", method: rcg_discrete, overrides: [phase_bits=0]}
        - {label: "ZF-WF theta=1, b=1", method: zf_wf, overrides: [phase_bits=1]}
        - {label: "ZF-WF theta=1, b=inf", method: zf_wf, overrides: [phase_bits=0]}
        - {label: "DRL, b=1", method: "${figure.drl_method}", overrides: [phase_bits=1]}
        - {label: "DRL, b=2", method: "${figure.drl_method}", overrides: [phase_bits=2]}
        - {label: "DRL, b=3", method: "${figure.drl_method}", overrides: [phase_bits=3]}
        - {label: "DRL, b=inf", method: "${figure.drl_method}", overrides: [phase_bits=0]}
    - label: "CSI NMSE [dB] (scenario=paper_aperture, continuous phases)"
      x_key: NMSE_dB
      overrides: [scenario=paper_aperture]
      curves:
        - {label: "AO, NMSE_dB=-30", method: ao, overrides: [csi_nmse=0.001]}
        - {label: "AO, NMSE_dB=-20", method: ao, overrides: [csi_nmse=0.01]}
        - {label: "AO, NMSE_dB=-10", method: ao, overrides: [csi_nmse=0.1]}
        - {label: "AO, NMSE_dB=0", method: ao, overrides: [csi_nmse=1.0]}
        - {label: "RCG, NMSE_dB=-30", method: rcg, overrides: [csi_nmse=0.001]}
        - {label: "RCG, NMSE_dB=-20", method: rcg, overrides: [csi_nmse=0.01]}
        - {label: "RCG, NMSE_dB=-10", method: rcg, overrides: [csi_nmse=0.1]}
        - {label: "RCG, NMSE_dB=0", method: rcg, overrides: [csi_nmse=1.0]}
        - {label: "ZF-WF theta=1, NMSE_dB=-30", method: zf_wf, overrides: [csi_nmse=0.001]}
        - {label: "ZF-WF theta=1, NMSE_dB=-20", method: zf_wf, overrides: [csi_nmse=0.01]}
        - {label: "ZF-WF theta=1, NMSE_dB=-10", method: zf_wf, overrides: [csi_nmse=0.1]}
        - {label: "ZF-WF theta=1, NMSE_dB=0", method: zf_wf, overrides: [csi_nmse=1.0]}
        - {label: "DRL, NMSE_dB=-30", method: "${figure.drl_method}", overrides: [csi_nmse=0.001]}
        - {label: "DRL, NMSE_dB=-10", method: "${figure.drl_method}", overrides: [csi_nmse=0.1]}
        - {label: "DRL, NMSE_dB=0", method: "${figure.drl_method}", overrides: [csi_nmse=1.0]}
  scales:
    smoke: [figure.num_channels=2, "figure.solver_options.ao={restarts: 1, max_iters: 3}",
            "figure.solver_options.rcg={restarts: 1, max_iters: 5, polish_iters: 2}",
            "figure.solver_options.rcg_discrete={restarts: 1, max_iters: 5, polish_iters: 2}",
            figure.bootstrap=20]
    paper: [figure.num_channels=128, "figure.solver_options.ao={restarts: 8, max_iters: 600}",
            "figure.solver_options.rcg={restarts: 8, max_iters: 400}",
            "figure.solver_options.rcg_discrete={restarts: 8, max_iters: 400}"]
  notes:
    - "phase_bits=b: every RIS element takes one of 2^b uniform phases (b=inf: continuous, the paper's model); the solvers' outputs, the env's actions and random search are realised by ris_thz.system.feasible_phases."
    - "ZF-WF theta=1 is on every b-bit grid (level 0), so its curve is flat in b: it is the floor the RIS must beat."
    - "csi_nmse: the BS's channel estimate has this NMSE (linear; ris_thz.channel.csi, gaussian model); every scheme and the policy design on the estimate, the rates are scored on the true channels."

hydra:
  sweeper:
    params:
      figure.part: range(0,33)
