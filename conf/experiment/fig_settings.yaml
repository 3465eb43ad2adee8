# @package _global_
# Paper Fig. "settings": total throughput vs distance for N_i in {64, 128} x K in {4, 32}, I=2, M=8 (V.C).
#   python -m ris_thz.figures only=[fig_settings]
#   python -m ris_thz.figures -m +experiment=fig_settings scale=paper hydra/launcher=slurm
# Every DRL curve has an AO reference curve with the same overrides on the same seeded channels per distance
# (dashed, same colour), so that the claims are judged on the physics as well as on the (short) DRL training.
# DRL curves (method ${figure.drl_method} = policy): ONE held-out policy per (panel, curve), trained on fresh
# channels spread over figure.policy.distance_range (null: [min, max] of figure.distances, so no plotted point
# is out of its training range) and evaluated (single deterministic action) on the same seeded channels as the
# AO curves at EVERY distance; figure.policy.distance_range=[10,10] trains at 10 m only (the former form).
# figure.drl_method=drl brings back the former form: one online DDPG run per distance of figure.drl_distances.
hop: 2
antennas: 8

figure:
  name: fig_settings
  kind: distance
  paper_ref: fig:settings
  title: "Total throughput vs distance under different system settings (I=2, M=8)"
  distances: [1, 2.5, 5, 10, 15, 20]   # quick scale, every curve (paper scale: 1..20 m in 1 m steps, below)
  drl_distances: [1, 10, 20]            # figure.drl_method=drl only: one online DDPG run per distance
  num_channels: 8
  policy:                               # the DRL curves (method policy)
    distance: 10                        # the policy's own summary distance [m]; keep it in `distances` at every scale
    distance_range: null                # [lo, hi] m of its training channels; null: the figure's distance axis
    # the learner: critic-free exact sum-rate policy on the GNN (docs/results.md, "Learned beamformers"); the env's
    # observation / whitening are unused by the GNN (it reads the raw channels), cascaded + none keep them cheap
    overrides: [agent=sumrate, network=gnn, env.observation=cascaded, env.normalization=none]
    scales:                             # updates = episodes x episode_steps, each on num_envs fresh channels
      smoke: [num_envs=4, budget.episodes=1, budget.episode_steps=2, network.hidden=16, network.refine_steps=0, network.rate_steps=0,
              network.user_chains=0, network.select_best=false]
      quick: [num_envs=32, budget.episodes=1, budget.episode_steps=25]
      paper: [num_envs=128, budget.episodes=3, budget.episode_steps=100]   # the measured recipe of docs/results.md
  solver_options:
    ao: {restarts: 1, max_iters: 20}
  panels:
    - label: "scenario=paper"
      overrides: [scenario=paper]
      curves: &curves
        - {label: "DRL, N_i=64, K=4", method: "${figure.drl_method}", overrides: [ris_elements=64, users=4]}
        - {label: "DRL, N_i=128, K=4", method: "${figure.drl_method}", overrides: [ris_elements=128, users=4]}
        - {label: "DRL, N_i=64, K=32", method: "${figure.drl_method}", overrides: [ris_elements=64, users=32]}
        - {label: "DRL, N_i=128, K=32", method: "${figure.drl_method}", overrides: [ris_elements=128, users=32]}
        - {label: "AO, N_i=64, K=4 (reference)", method: ao, overrides: [ris_elements=64, users=4]}
        - {label: "AO, N_i=128, K=4 (reference)", method: ao, overrides: [ris_elements=128, users=4]}
        - {label: "AO, N_i=64, K=32 (reference)", method: ao, overrides: [ris_elements=64, users=32]}
        - {label: "AO, N_i=128, K=32 (reference)", method: ao, overrides: [ris_elements=128, users=32]}
    - label: "scenario=paper_aperture"
      overrides: [scenario=paper_aperture]
      curves: *curves
  scales:
    smoke: [figure.num_channels=4, "figure.distances=[2,10,20]", "figure.drl_distances=[2,20]",
            "figure.solver_options.ao.max_iters=5", figure.bootstrap=50]
    paper: [figure.num_channels=256, "figure.distances=[1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20]",
            "figure.drl_distances=[]", "figure.solver_options.ao={restarts: 8, max_iters: 2000}"]
  notes:
    - "AO reference curves (method ao: alternating optimisation, same overrides and the same seeded channels per distance as the DRL curve of that setting) judge the claims independently of how well the DRL policy is trained; AO's precoder block is WMMSE, so it stays feasible at K=32 > M=8."

hydra:
  sweeper:
    params:
      figure.part: range(0,16)
