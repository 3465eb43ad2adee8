# @package _global_
# Paper Fig. "comparison": total throughput vs transmission distance, M=8, N_i=128, K=32 (Section V.B).
#   python -m ris_thz.figures only=[fig_comparison]                       # all panels, in-process
#   python -m ris_thz.figures -m +experiment=fig_comparison scale=paper hydra/launcher=slurm
#        -> one job per (panel, curve) (figure.part), then: python -m ris_thz.figures replot=<multirun dir>
# K=32 > M=8 makes ZF infeasible: the K=32 panels use RZF without RIS (named in the legend); every panel adds
# WMMSE without RIS (the strongest no-RIS precoder), so that AO's WMMSE precoder is not mistaken for a RIS gain
# and the "+50 %" claim is judged against the paper's ZF and against the best no-RIS curve; the K=4 panels are
# the feasible variant with the paper's full-digital ZF.
# DRL curves (method ${figure.drl_method} = policy): ONE held-out policy per (panel, curve), trained on fresh
# channels spread over figure.policy.distance_range (null: [min, max] of figure.distances, so no plotted point
# is out of its training range) and evaluated (single deterministic action) on the same seeded channels as the
# classical curves at EVERY distance; figure.policy.distance_range=[10,10] trains at 10 m only (the former form).
# figure.drl_method=drl brings back the former form: one online DDPG run per distance of figure.drl_distances.
antennas: 8
ris_elements: 128
users: 32

figure:
  name: fig_comparison
  kind: distance
  paper_ref: fig:comparison
  title: "Total throughput vs transmission distance (M=8, N_i=128)"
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
    - label: "K=32 (stated setting), scenario=paper"
      overrides: [users=32, scenario=paper]
      curves: &curves_k32
        - {label: "RZF without RIS (ZF infeasible for K>M)", method: rzf, overrides: [hop=0]}
        - {label: "WMMSE without RIS (reference)", method: wmmse, overrides: [hop=0]}
        - {label: "AO, single hop", method: ao, overrides: [hop=1]}
        - {label: "DRL, single hop", method: "${figure.drl_method}", overrides: [hop=1]}
        - {label: "DRL, two hops", method: "${figure.drl_method}", overrides: [hop=2]}
        - {label: "AO, two hops (reference)", method: ao, overrides: [hop=2]}
    - label: "K=4 (feasible variant), scenario=paper"
      overrides: [users=4, scenario=paper]
      curves: &curves_k4
        - {label: "ZF without RIS", method: zf, overrides: [hop=0]}
        - {label: "WMMSE without RIS (reference)", method: wmmse, overrides: [hop=0]}
        - {label: "AO, single hop", method: ao, overrides: [hop=1]}
        - {label: "DRL, single hop", method: "${figure.drl_method}", overrides: [hop=1]}
        - {label: "DRL, two hops", method: "${figure.drl_method}", overrides: [hop=2]}
        - {label: "AO, two hops (reference)", method: ao, overrides: [hop=2]}
    - label: "K=32 (stated setting), scenario=paper_aperture"
      overrides: [users=32, scenario=paper_aperture]
      curves: *curves_k32
    - label: "K=4 (feasible variant), scenario=paper_aperture"
      overrides: [users=4, scenario=paper_aperture]
      curves: *curves_k4
    # geometry where a second hop can win (RISs 1 m behind the BS and the users) with the fitted
    # receiver-side loss that puts the crossings on the paper's 1-20 m axis (K=4 only: time budget). Without the
    # loss (scenario=paper_ends) every curve stays above 1 Gbps to 20 m, so that panel is left out here.
    - label: "K=4 (feasible variant), scenario=paper_calibrated"
      overrides: [users=4, scenario=paper_calibrated]
      curves: *curves_k4
  scales:
    smoke: [figure.num_channels=4, "figure.distances=[2,10,20]", "figure.drl_distances=[2,20]",
            "figure.solver_options.ao.max_iters=5", figure.bootstrap=50]
    paper: [figure.num_channels=256, "figure.distances=[1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20]",
            "figure.drl_distances=[]", "figure.solver_options.ao={restarts: 8, max_iters: 2000}"]
  notes:
    - "ZF without RIS is evaluated on the I=0 system (hop=0: no RIS links at all), on the same seeded channels per distance."

hydra:
  sweeper:
    params:
      figure.part: range(0,30)
