# @package _global_
# Beyond the paper: a deployed RIS network (scenario=paper_network: a 20 m x 8 m room, RISs on the side walls, a
# partition wall at x = 10 m) where every user gets its own route, against the paper's fixed chain. Per R in
# figure.routing.num_ris deployed RISs: the share of users served at >= 1 Gbps, the 1 Gbps range (the largest
# distance where the median user of a distance bin is covered), the hop counts of the assigned routes and a top
# view of the largest deployment with its routes (ris_thz.experiments.routing).
#   python -m ris_thz.figures only=[fig_routing]
# Every curve of the panel solves the same held-out channels per R (seed + budget.eval_seed_offset).
# "routed (learned)": the learned router of figure.routing.learner=<run dir> (train scenario=paper_network); absent while null.
users: 4
antennas: 8
ris_elements: 64

figure:
  name: fig_routing
  kind: routing
  paper_ref: "beyond the paper: per-user routes through a deployed RIS network instead of the fixed chain"
  title: "RIS network: coverage at 1 Gbps vs deployed RISs R, no RIS / fixed chain / routed (K=4, M=8, N=64)"
  num_channels: 8
  threshold_gbps: 1.0
  routing:
    num_ris: [1, 2, 4, 8]
    learner: null                                 # a router run dir / checkpoint: null = its curve is absent
    range_edges_m: [2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 20.0]   # distance bins of the 1 Gbps range (m)
  solver_options:
    route: {refine_iters: 100}
    fixed_chain: {refine_iters: 100}
  panels:
    - label: "paper_network room (walls layout, partition at x=10 m)"
      overrides: [scenario=paper_network]
      curves:
        - {label: "no RIS (WMMSE)", method: wmmse_no_ris}
        - {label: "fixed chain (best per channel)", method: fixed_chain}
        - {label: "routed (classical route)", method: route}
        - {label: "routed (learned)", method: learned_router}
  scales:
    smoke: [figure.num_channels=2, "figure.routing.num_ris=[1,2]", "figure.solver_options.route.refine_iters=5",
            "figure.solver_options.fixed_chain.refine_iters=5"]
    paper: [figure.num_channels=64]
  notes:
    - "per-user throughput on the exact network model (every walk up to scenario.network.max_bounces reflections); covered: >= threshold_gbps; each R has its own deployment (walls layout) and draws, the same for every curve"
    - "fixed chain: the best common chain per channel over every simple path of 1..max_bounces RISs, refined on its own links (the paper's model) and scored on the network"

hydra:
  sweeper:
    params:
      figure.part: range(0,4)
