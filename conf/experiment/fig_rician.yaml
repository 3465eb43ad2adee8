# @package _global_
# Paper Fig. "kfactor": total throughput vs distance for I in {1, 2} x K_H=K_g=K_w in {1, 10} (V.E).
#   python -m ris_thz.figures only=[fig_rician]
#   python -m ris_thz.figures -m +experiment=fig_rician scale=paper hydra/launcher=slurm
# Every DRL curve has an AO reference curve with the same overrides on the same seeded channels per distance
# (dashed, same colour), so that the claims are judged on the physics as well as on the (short) DRL training.
# DRL curves (method ${figure.drl_method} = policy): ONE held-out policy per (panel, curve), trained on fresh
# channels spread over figure.policy.distance_range (null: [min, max] of figure.distances, so no plotted point
# is out of its training range) and evaluated (single deterministic action) on the same seeded channels as the
# AO curves at EVERY distance; figure.policy.distance_range=[10,10] trains at 10 m only (the former form).
# figure.drl_method=drl brings back the former form: one online DDPG run per distance of figure.drl_distances.
antennas: 8
users: 4
ris_elements: 64

figure:
  name: fig_rician
  kind: distance
  paper_ref: fig:kfactor
  title: "Total throughput vs distance for Rician factors 1 and 10 (M=8, N_i=64, K=4)"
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
        - {label: "DRL, I=1, K_H=K_g=K_w=1", method: "${figure.drl_method}", overrides: [hop=1, rician_k=1]}
        - {label: "DRL, I=1, K_H=K_g=K_w=10", method: "${figure.drl_method}", overrides: [hop=1, rician_k=10]}
        - {label: "DRL, I=2, K_H=K_g=K_w=1", method: "${figure.drl_method}", overrides: [hop=2, rician_k=1]}
        - {label: "DRL, I=2, K_H=K_g=K_w=10", method: "${figure.drl_method}", overrides: [hop=2, rician_k=10]}
        - {label: "AO, I=1, K_H=K_g=K_w=1 (reference)", method: ao, overrides: [hop=1, rician_k=1]}
        - {label: "AO, I=1, K_H=K_g=K_w=10 (reference)", method: ao, overrides: [hop=1, rician_k=10]}
        - {label: "AO, I=2, K_H=K_g=K_w=1 (reference)", method: ao, overrides: [hop=2, rician_k=1]}
        - {label: "AO, I=2, K_H=K_g=K_w=10 (reference)", method: ao, overrides: [hop=2, rician_k=10]}
    - label: "scenario=paper_aperture"
      overrides: [scenario=paper_aperture]
      curves: *curves
    # Rician claim by regime. paper (above) is direct-link dominated; paper_calibrated puts the
    # curves at the coverage edge (AO reference only: time budget)
    - label: "scenario=paper_calibrated"
      overrides: [scenario=paper_calibrated]
      curves:
        - {label: "AO, I=1, K_H=K_g=K_w=1 (reference)", method: ao, overrides: [hop=1, rician_k=1]}
        - {label: "AO, I=1, K_H=K_g=K_w=10 (reference)", method: ao, overrides: [hop=1, rician_k=10]}
        - {label: "AO, I=2, K_H=K_g=K_w=1 (reference)", method: ao, overrides: [hop=2, rician_k=1]}
        - {label: "AO, I=2, K_H=K_g=K_w=10 (reference)", method: ao, overrides: [hop=2, rician_k=10]}
  scales:
    smoke: [figure.num_channels=4, "figure.distances=[2,10,20]", "figure.drl_distances=[2,20]",
            "figure.solver_options.ao.max_iters=5", figure.bootstrap=50]
    paper: [figure.num_channels=256, "figure.distances=[1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20]",
            "figure.drl_distances=[]", "figure.solver_options.ao={restarts: 8, max_iters: 2000}"]
  notes:
    - "The paper's users are K=32 or 4 here unspecified; K=4 (feasible ZF-type precoders) is used."
    - "AO reference curves (method ao: alternating optimisation, same overrides and the same seeded channels per distance as the DRL curve of that setting) judge the claims independently of how well the DRL policy is trained."

hydra:
  sweeper:
    params:
      figure.part: range(0,20)
