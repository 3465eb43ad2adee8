# @package _global_
# Beyond the paper: a ray-traced street corner (Sionna RT, extra raytrace: make install-raytrace). Throughput of
# one user walking from the main street of simple_street_canyon into a side street, BS in the main street
# (scene (0, -4, 1.5) m): the first half of the line sees the BS, behind the corner building the direct link is
# only reflections off the buildings. No RIS, one RIS at the corner (on the far building's wall, facing by the
# bisector of the BS and the side street), two RISs (one more on the near side of the main street). Isotropic
# elements (the paper's per-hop Friis) against the aperture element (4 pi A cos theta / lambda^2 per side).
# The learned policy's curve (aperture panel, two hops) is drawn when figure.raytraced.checkpoint names a run.
# Not in the default set of `make figures` (it needs the ray tracer):
#   python -m ris_thz.figures only=[fig_raytraced]
# Layout coordinates: the BS at the origin; scene = layout + raytrace.origin_m.
defaults:
  - override /scenario: raytraced

hop: 2
users: 1
antennas: 8
ris_elements: 64
tx_power_w: 10.0

scenario:
  raytrace:
    origin_m: [0.0, -4.0, 1.5]

figure:
  name: fig_raytraced
  kind: raytraced
  paper_ref: "beyond the paper: a ray-traced street corner (Sionna RT)"
  title: "Ray-traced street corner (simple_street_canyon, 0.12 THz): throughput along the user's path, no RIS vs one vs two RIS hops (M=8, N_i=64, K=1)"
  raytraced:
    start_m: [22.0, 0.0, 0.0]   # layout coordinates of the first user position (scene (22, -4, 1.5): main street)
    stop_m: [22.0, 38.0, 0.0]   # ... and of the last (scene (22, 34, 1.5): deep in the side street)
    positions: 20
    checkpoint: null            # a training run (dir or checkpoint.pt) at hop=2 users=1 antennas=8 ris_elements=64: the learned curve
  solver_options:
    ao: {restarts: 2}
  notes:
    - "one user at a time (K=1): realisation b is the user at position b; single-user rate, throughput = 12 GHz x rate"
    - "no RIS: ZF (= MRT for K=1) on the traced direct link of the one-hop trace (the direct link is the same trace for every RIS layout)"
    - "N_i=256 panel: one hop only, a 256 x 256 RIS-RIS trace takes too long on this CPU (N_i=256 one-hop trace: 158 s loaded)"
    - "the RIS panels are points (they neither block nor scatter); every RIS is placed by raytrace.ris_centres_m and faces by the bisector of its neighbours (ris_facing=bisector)"
  panels:
    - label: "isotropic elements (per-hop Friis)"
      overrides: [scenario.element_model=isotropic]
      curves: &curves
        - {label: "no RIS (direct link, ZF)", method: zf_no_ris, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
        - {label: "AO, one RIS hop (corner)", method: ao, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
        - {label: "AO, two RIS hops", method: ao, overrides: [hop=2, "scenario.raytrace.ris_centres_m=[[8.0,-3.9,0.0],[31.8,17.0,0.0]]"]}
    - label: "aperture elements (4 pi A cos theta / lambda^2)"
      overrides: [scenario.element_model=aperture]
      curves:
        - {label: "no RIS (direct link, ZF)", method: zf_no_ris, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
        - {label: "AO, one RIS hop (corner)", method: ao, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
        - {label: "AO, two RIS hops", method: ao, overrides: [hop=2, "scenario.raytrace.ris_centres_m=[[8.0,-3.9,0.0],[31.8,17.0,0.0]]"]}
        # drawn only with figure.raytraced.checkpoint=<a run trained at these sizes: hop=2 users=1 antennas=8 ris_elements=64>
        - {label: "learned policy (checkpoint), two RIS hops", method: policy, overrides: [hop=2, "scenario.raytrace.ris_centres_m=[[8.0,-3.9,0.0],[31.8,17.0,0.0]]"]}
    - label: "aperture elements, N_i=256 (one hop only)"
      overrides: [scenario.element_model=aperture, ris_elements=256]
      curves:
        - {label: "no RIS (direct link, ZF)", method: zf_no_ris, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
        - {label: "AO, one RIS hop (corner)", method: ao, overrides: [hop=1, "scenario.raytrace.ris_centres_m=[[31.8,17.0,0.0]]"]}
  scales:
    smoke: [figure.raytraced.positions=4, scenario.raytrace.samples_per_src=2000]
    paper: [figure.raytraced.positions=40, "figure.solver_options.ao.restarts=8"]

hydra:
  sweeper:
    params:
      figure.part: range(0,9)
