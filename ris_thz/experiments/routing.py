"""Coverage of a RIS network: the share of users served at >= a throughput threshold and the distance up to which
they are served, against the number of deployed RISs R, for the schemes of a network (no RIS, the best fixed
chain, the routers), and the hop counts of the routes they choose.

Two entry points share the rows, the summary and the drawing below:

* the tool ``python -m ris_thz.experiments.routing --ris 1 2 4 8 --channels 16 --out runs/routing``: for every R
  the scenario ``paper_network`` (``--users``, ``--antennas``, ``--elements`` set K, M, N) is sampled once with
  ``--seed`` and every scheme solves the same channels; writes ``coverage.csv`` and ``coverage.png`` and prints
  the summary table;
* the figure ``fig_routing`` (``python -m ris_thz.figures only=[fig_routing]``, ``figure.kind: routing``,
  :func:`run_routing_figure`): every (panel, curve) at every R of ``figure.routing.num_ris`` on the held-out set
  of the panel's network scenario (:func:`ris_thz.evaluation.heldout_channels`, seed ``seed +
  budget.eval_seed_offset``, the same channels for every curve of a panel), ``routing.csv`` + ``deployment.json``,
  the PNG (:func:`plot_routing_figure`) and the REPORT section (:func:`table_lines`; the verdicts:
  :func:`ris_thz.experiments.report.assess_routing`).

Per user k its rate R_k (eq. sys_6 summands, on the exact network channel :func:`ris_thz.system.network_channel`)
times the bandwidth is its throughput; a user is *covered* at >= ``threshold_gbps``. The *1 Gbps range*
(:func:`user_range`): users binned by their distance to the BS (``range_edges_m``), the median throughput of each
non-empty bin against its centre, and the largest distance where that curve is >= the threshold
(:func:`ris_thz.experiments.coverage.coverage_range`: linear interpolation, censored when the curve never reaches
it or is still above at the last bin), i.e. where the median user at that distance is still covered.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import torch

from ..beamforming import solve
from ..beamforming.base import composite_channel
from ..beamforming.routing import NETWORK_DEFAULT_SCHEMES
from ..channel import ScenarioConfig, make_generator, sample_channels
from ..channel.plot import save_figure
from ..rundir import write_csv, write_json_atomic
from .scenario_plot import load_preset
from ..system import user_rates
from .coverage import ABOVE, NEVER, coverage_range

SCHEMES = NETWORK_DEFAULT_SCHEMES
FIELDS = ["num_ris", "scheme", "channel", "user", "throughput_gbps", "hops", "route", "x_m", "y_m", "distance_m",
          "solve_time_ms"]
CSV_FIELDS = ["panel", "curve", "method", "num_ris", "channel", "user", "throughput_gbps", "hops", "route", "x_m",
              "y_m", "distance_m", "solve_time_ms"]  # the figure's routing.csv (= runner.CSV_FIELDS["routing"])
LEARNED = "learned_router"  # the method of the "routed (learned)" curve: absent while figure.routing.learner is null
DEFAULTS = {"num_ris": [1, 2, 4, 8], "learner": None, "range_edges_m": [2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 20.0]}
# the claim's verdict (report.assess_routing): routing covers >= COVERAGE_MARGIN more of the users than the fixed chain at
# some R >= 2 *and* >= TWO_HOP_SHARE of its users are on two-hop routes there
COVERAGE_MARGIN = 0.05
TWO_HOP_SHARE = 0.10


def network_scenario(num_ris: int, users: int = 4, antennas: int = 8, elements: int = 64) -> ScenarioConfig:
    """``scenario=paper_network`` (conf/scenario/paper_network.yaml) with R = ``num_ris`` RISs."""
    return with_ris(load_preset("paper_network", users=users, antennas=antennas, ris_elements=elements), num_ris)


def with_ris(cfg: ScenarioConfig, num_ris: int) -> ScenarioConfig:
    """A network scenario with R = ``num_ris`` RISs (its layout places them)."""
    return dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, num_ris=int(num_ris)))


def route_text(nodes) -> str:
    """A route's RIS indices from the BS side as ``"2>0"`` ("" = the direct link only)."""
    return ">".join(str(int(r)) for r in nodes if int(r) >= 0)


def scheme_rows(channels, scheme: str, cfg: ScenarioConfig, seed: int, options: dict | None = None) -> list[dict]:
    """One row per channel x user of ``scheme`` (:func:`ris_thz.beamforming.solve`) on ``channels``: throughput
    (Gbps), hops and route of the user's assigned route (``info["routes"]``; 0 / "" without one), its position
    and distance to the BS (m), the solve time per channel (ms)."""
    bf = solve(scheme, channels, power=cfg.tx_power_w, seed=int(seed), **(options or {}))
    h = channels.w if bf.info.get("channel") == "direct" else composite_channel(channels, bf.phases)
    gbps = (user_rates(h, bf.F, channels.noise_tensor()) * cfg.bandwidth_hz / 1e9).cpu()  # [B, K]
    hops = bf.info.get("hops", torch.zeros_like(gbps, dtype=torch.long)).cpu()
    return user_rows(channels, scheme, gbps, hops, bf.info.get("routes"), 1e3 * bf.time_per_channel_s)


def user_rows(channels, scheme: str, gbps, hops, routes, ms: float) -> list[dict]:
    """One row per channel x user: throughput ``gbps`` [B, K], ``hops`` [B, K] (-1: no assigned route), the
    ``routes`` [B, K, L] RIS indices or None, position and distance to the BS (m), ``ms`` per channel."""
    pos = channels.network.user_positions.cpu()  # [B, K, 3]
    rows = []
    for b in range(gbps.shape[0]):
        for k in range(gbps.shape[1]):
            x, y = float(pos[b, k, 0]), float(pos[b, k, 1])
            rows.append({"num_ris": channels.network.num_ris, "scheme": scheme, "channel": b, "user": k,
                         "throughput_gbps": float(gbps[b, k]), "hops": int(hops[b, k]),
                         "route": "" if routes is None else route_text(routes[b, k].tolist()),
                         "x_m": x, "y_m": y, "distance_m": math.hypot(x, y), "solve_time_ms": ms})
    return rows


def deployment(channels) -> dict:
    """The drawing of a deployment: RIS centres and normals (x, y), the obstacles, as lists (JSON)."""
    net = channels.network
    return {"centres": net.centres[:, :2].tolist(), "normals": net.normals[:, :2].tolist(),
            "obstacles": torch.as_tensor(channels.meta["obstacles"]).tolist()}


def coverage_rows(num_ris: int, num_channels: int, seed: int = 1234, schemes=SCHEMES, solver_options=None,
                  keep: dict | None = None, **sizes) -> list[dict]:
    """The tool's rows at R = ``num_ris`` (module doc); ``keep`` (a dict) receives the deployment."""
    cfg = network_scenario(num_ris, **sizes)
    channels = sample_channels(cfg, int(num_channels), generator=make_generator(int(seed)))
    if keep is not None:
        keep[int(num_ris)] = deployment(channels)
    rows = []
    for scheme in schemes:
        rows += scheme_rows(channels, scheme, cfg, seed, (solver_options or {}).get(scheme, {}))
    return rows


# ---- summaries -------------------------------------------------------------------------------------------------
def user_range(rows: list[dict], edges, threshold_gbps: float = 1.0) -> tuple[float, int]:
    """(range m, status) of one curve's user rows (module doc): median throughput per distance bin of ``edges``
    (users beyond the last edge in the last bin, before the first in the first), empty bins dropped, then
    :func:`~ris_thz.experiments.coverage.coverage_range` on the bin centres. (nan, NEVER) without rows."""
    edges = [float(e) for e in edges]
    bins: dict[int, list[float]] = {}
    for r in rows:
        i = sum(float(r["distance_m"]) >= e for e in edges[1:-1])  # 0 .. len(edges) - 2
        bins.setdefault(i, []).append(float(r["throughput_gbps"]))
    if not bins:
        return math.nan, NEVER
    keys = sorted(bins)
    centres = [0.5 * (edges[i] + edges[i + 1]) for i in keys]
    medians = [float(torch.tensor(bins[i], dtype=torch.float64).median()) for i in keys]
    rng, status = coverage_range(centres, [medians], threshold_gbps)
    return float(rng[0]), int(status[0])


def summary(rows: list[dict], threshold_gbps: float = 1.0, edges=None, key: str = "scheme") -> list[dict]:
    """Per (``key``, R) [and panel, when the rows have one]: coverage share (users >= ``threshold_gbps``), mean sum
    throughput over the channels (Gbps), hop histogram {hops: users}, share of users on routes of >= 2 hops,
    ms per channel, and with ``edges`` the 1 Gbps range (:func:`user_range`)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r.get("panel", ""), r[key], int(r["num_ris"])), []).append(r)
    out = []
    for (panel, name, R), rs in groups.items():
        hops: dict[int, int] = {}
        for r in rs:
            if int(r["hops"]) >= 0:  # -1: no assigned route (the learned router co-phases every RIS)
                hops[int(r["hops"])] = hops.get(int(r["hops"]), 0) + 1
        e = {"panel": panel, key: name, "num_ris": R, "users": len(rs),
             "coverage": sum(float(r["throughput_gbps"]) >= threshold_gbps for r in rs) / len(rs),
             "mean_sum_gbps": sum(float(r["throughput_gbps"]) for r in rs) / len({r["channel"] for r in rs}),
             "hops": dict(sorted(hops.items())), "two_hop_share": sum(v for h, v in hops.items() if h >= 2) / len(rs),
             "ms_per_channel": float(rs[0]["solve_time_ms"])}
        if edges is not None:
            e["range_m"], e["range_status"] = user_range(rs, edges, threshold_gbps)
        out.append(e)
    return out


def range_text(rng: float, status: int, edges) -> str:
    """``12.3 m``, ``>= 18.5 m`` (still covered at the last bin) or ``< 3.5 m`` (never)."""
    first, last = 0.5 * (float(edges[0]) + float(edges[1])), 0.5 * (float(edges[-2]) + float(edges[-1]))
    if status == NEVER:
        return f"< {first:g} m"
    if status == ABOVE:
        return f">= {rng:g} m" if math.isfinite(rng) else f">= {last:g} m"
    return f"{rng:.1f} m"


# ---- drawing (shared by the tool and the figure) ---------------------------------------------------------------
def draw_vs_ris(ax, table: list[dict], value: str, key: str, ylabel: str, ylim=None) -> None:
    """``value`` of every ``key`` (scheme / curve) against R (log axis, the R values as ticks)."""
    for name in dict.fromkeys(e[key] for e in table):
        pts = sorted((e["num_ris"], e[value]) for e in table if e[key] == name)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=name)
    rs = sorted({e["num_ris"] for e in table})
    ax.set(xlabel="deployed RISs R", ylabel=ylabel, xscale="log")
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.minorticks_off()
    ax.set_xticks(rs, [str(r) for r in rs])
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def draw_hops(ax, table: list[dict], key: str) -> None:
    """Hop histogram of every ``key`` at the largest R."""
    top = max(e["num_ris"] for e in table)
    names = list(dict.fromkeys(e[key] for e in table))
    width = 0.8 / max(1, len(names))
    for i, name in enumerate(names):
        hist = next(e["hops"] for e in table if e[key] == name and e["num_ris"] == top)
        ax.bar([h + i * width for h in hist], list(hist.values()), width=width, label=name)
    hops = sorted({h for e in table for h in e["hops"]})
    ax.set_xticks([h + 0.4 - width / 2 for h in hops], [str(h) for h in hops])
    ax.set(xlabel="hops of the assigned route", ylabel="users", title=f"R = {top}")
    ax.legend(fontsize=7)


def draw_top_view(ax, dep: dict, users: list[dict], title: str) -> None:
    """Walls / obstacles, the BS, the RISs with their normals, ``users`` (rows of one channel: x_m, y_m, route)
    and each user's route (dashed; dotted: the direct link only)."""
    for x1, y1, x2, y2 in dep["obstacles"]:
        ax.plot([x1, x2], [y1, y2], "k-", lw=3)
    c, n = dep["centres"], dep["normals"]
    ax.scatter([0], [0], marker="^", s=120, color="tab:blue", label="BS", zorder=3)
    ax.scatter([p[0] for p in c], [p[1] for p in c], marker="s", s=70, color="tab:green", label="RIS", zorder=3)
    ax.quiver([p[0] for p in c], [p[1] for p in c], [v[0] for v in n], [v[1] for v in n], color="tab:green",
              angles="xy", scale_units="xy", scale=1, width=0.004)
    ax.scatter([u["x_m"] for u in users], [u["y_m"] for u in users], color="tab:orange", s=25, label="users",
               zorder=3)
    for u in users:
        nodes = [int(r) for r in str(u["route"]).split(">") if r != ""]
        pts = [(0.0, 0.0)] + [tuple(c[r]) for r in nodes] + [(u["x_m"], u["y_m"])]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "--" if nodes else ":", lw=1)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="lower right")


def plot_routing(table: list[dict], deployments: dict, rows: list[dict], path: Path,
                 threshold_gbps: float = 1.0) -> Path:
    """The tool's PNG: coverage share vs R per scheme; the hop histogram at the largest R; a top view of that
    deployment with channel 0's users and the routes of ``route``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    draw_vs_ris(axes[0], table, "coverage", "scheme", f"share of users >= {threshold_gbps:g} Gbps", (0, 1))
    draw_hops(axes[1], table, "scheme")
    top = max(e["num_ris"] for e in table)
    users = [r for r in rows if r["num_ris"] == top and r["scheme"] == "route" and r["channel"] == 0]
    draw_top_view(axes[2], deployments[top], users, "routes of `route` (dotted: no RIS route assigned)")
    return save_figure(fig, path)


# ---- the figure (figure.kind: routing) -------------------------------------------------------------------------
def settings(fig) -> dict:
    """``figure.routing`` over :data:`DEFAULTS`, checked (ValueError naming the key)."""
    raw = fig.get("routing") if hasattr(fig, "get") else fig["routing"]
    s = dict(DEFAULTS, **(dict(raw) if raw else {}))
    rs = [int(r) for r in s["num_ris"]]
    if not rs or any(r < 1 for r in rs) or sorted(set(rs)) != rs:
        raise ValueError(f"figure.routing.num_ris: must be increasing integers >= 1, got {list(s['num_ris'])}")
    edges = [float(e) for e in s["range_edges_m"]]
    if len(edges) < 3 or any(b <= a for a, b in zip(edges, edges[1:])) or edges[0] < 0:
        raise ValueError(f"figure.routing.range_edges_m: must be >= 3 increasing distances >= 0 (m), got {edges}")
    return dict(s, num_ris=rs, range_edges_m=edges)


def count_units(fig, task_list) -> int:
    """Progress-bar total: one solve per curve and R (the learned curve only with a learner)."""
    s = settings(fig)
    return sum(len(s["num_ris"]) for _, _, c in task_list if c.method != LEARNED or s["learner"])


def learned_router_rows(learner, channels, cfg: ScenarioConfig, seed: int) -> list[dict]:
    """The "routed (learned)" curve: the rows of :func:`scheme_rows` for the learned router trained in the run
    ``figure.routing.learner`` (a run dir or checkpoint of ``python -m ris_thz.train scenario=paper_network``),
    its held-out single action on ``channels`` at that run's P_t (it runs at any R). The router co-phases every
    RIS instead of assigning routes, so its rows have hops -1 (left out of the hop histogram)."""
    from ..evaluation.router import router_checkpoint_action

    timing: dict = {}
    try:
        _, F, phases = router_checkpoint_action(learner, channels, device=channels.device, timing=timing)
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"figure.routing.learner: {err}") from None
    h = composite_channel(channels, phases)
    gbps = (user_rates(h, F, channels.noise_tensor()) * cfg.bandwidth_hz / 1e9).cpu()
    return user_rows(channels, LEARNED, gbps, torch.full_like(gbps, -1, dtype=torch.long), None,
                     timing["inference_ms_per_channel"])


def run_routing_figure(plan, out: Path, bar, compose, save_point_config) -> list[dict]:
    """routing.csv rows of a ``kind: routing`` figure (module doc); writes ``deployment.json`` (per panel and R)."""
    from ..channel.config import as_scenario_config
    from ..config import resolve_device
    from ..evaluation import heldout_channels, heldout_seed

    cfg = plan.cfg
    fig = cfg.figure
    s = settings(fig)
    device = resolve_device(cfg.device)
    from omegaconf import OmegaConf

    options = OmegaConf.to_container(fig.solver_options, resolve=True) if fig.solver_options else {}
    rows, deployments = [], {}
    for task in plan.tasks:
        panel, curve = task.panel, task.curve
        if curve.method == LEARNED and not s["learner"]:
            continue  # no learner configured: the curve is absent
        pcfg = compose(task.overrides)
        save_point_config(out, panel, curve, pcfg)
        base = as_scenario_config(pcfg.scenario)
        if base.kind != "network":
            raise ValueError(f"figure.panels: {fig.name} needs a network scenario (scenario=paper_network), panel "
                             f"{panel.label!r} has scenario.kind={base.kind!r}")
        seed = heldout_seed(pcfg)
        for R in s["num_ris"]:
            bar.set_postfix_str(f"{panel.label[:30]} | {curve.label[:28]} | R={R}")
            sc = with_ris(base, R)
            channels = heldout_channels(sc, int(fig.num_channels), seed, device)
            deployments.setdefault(panel.label, {})[str(R)] = deployment(channels)
            new = (learned_router_rows(s["learner"], channels, sc, seed) if curve.method == LEARNED
                   else scheme_rows(channels, str(curve.method), sc, seed, options.get(str(curve.method), {})))
            for r in new:
                r.update(panel=panel.label, curve=curve.label, method=curve.method)
            rows += new
            bar.update(1)
    suffix = "" if fig.part is None else f".part{fig.part}"
    write_json_atomic(out / f"deployment.json{suffix}", deployments)
    return rows


def load_deployments(fig_dir: Path) -> dict:
    """``deployment.json`` (and the parts of a multirun) merged: {panel: {R: deployment}}."""
    out: dict = {}
    for f in sorted(Path(fig_dir).glob("deployment.json*")):
        for panel, by_r in json.loads(f.read_text()).items():
            out.setdefault(panel, {}).update(by_r)
    return out


def figure_table(meta: dict, rows: list[dict]) -> list[dict]:
    """:func:`summary` of a figure's rows per (panel, curve, R), with the 1 Gbps range."""
    s = settings(meta["figure"])
    return summary(rows, float(meta["figure"].get("threshold_gbps", 1.0)), s["range_edges_m"], key="curve")


def routed_curve(curves, methods: dict) -> str | None:
    """The first curve of method ``route`` (the classical router) among ``curves``."""
    return next((c for c in curves if methods.get(c) == "route"), None)


def table_lines(meta: dict, rows: list[dict]) -> list[str]:
    """REPORT.md's table: per panel, curve and R the coverage share, the 1 Gbps range, mean sum throughput, hop
    histogram and solve time; and whether the learned curve is absent."""
    spec = meta["figure"]
    s = settings(spec)
    thr = float(spec.get("threshold_gbps", 1.0))
    lines = ["", f"**Coverage at {thr:g} Gbps per user vs deployed RISs R** (share of users; range: the largest "
                 f"distance where the median user of a distance bin {s['range_edges_m']} m is covered)", "",
             "| panel | curve | R | coverage | range | mean sum [Gbps] | hops: users | ms / channel |",
             "|---|---|---|---|---|---|---|---|"]
    for e in figure_table(meta, rows):
        lines.append(f"| {e['panel']} | {e['curve']} | {e['num_ris']} | {e['coverage']:.3f} | "
                     f"{range_text(e['range_m'], e['range_status'], s['range_edges_m'])} | {e['mean_sum_gbps']:.1f} | "
                     f"{e['hops']} | {e['ms_per_channel']:.0f} |")
    learned = [c["label"] for p in spec.get("panels", []) for c in p.get("curves", []) if c.get("method") == LEARNED]
    if learned and not s["learner"]:
        lines += ["", f"- *{learned[0]}*: no learned router configured (`figure.routing.learner: null`), the curve "
                      "is absent."]
    return lines


def plot_routing_figure(meta: dict, rows: list[dict], path: Path) -> Path:
    """One row per panel: coverage share vs R, the 1 Gbps range vs R, the hop histogram at the largest R, a top
    view of that deployment with channel 0's users and the routed curve's routes (``deployment.json``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = meta["figure"]
    thr = float(spec.get("threshold_gbps", 1.0))
    table = figure_table(meta, rows)
    deps = load_deployments(Path(path).parent)
    methods = {r["curve"]: r["method"] for r in rows}
    panels = list(dict.fromkeys(e["panel"] for e in table))
    fig, axes = plt.subplots(len(panels), 4, figsize=(20, 4.5 * len(panels)), squeeze=False)
    for i, panel in enumerate(panels):
        items = [e for e in table if e["panel"] == panel]
        for e in items:  # censored ranges drawn at their bound
            e["range_plot"] = e["range_m"] if math.isfinite(e["range_m"]) else 0.0
        draw_vs_ris(axes[i][0], items, "coverage", "curve", f"share of users >= {thr:g} Gbps", (0, 1))
        axes[i][0].set_title(panel)
        draw_vs_ris(axes[i][1], items, "range_plot", "curve", f"{thr:g} Gbps range [m] (median user per bin)")
        draw_hops(axes[i][2], items, "curve")
        top = max(e["num_ris"] for e in items)
        routed = routed_curve(list(dict.fromkeys(e["curve"] for e in items)), methods)
        users = [r for r in rows if r["panel"] == panel and r["curve"] == routed and int(r["num_ris"]) == top
                 and int(r["channel"]) == 0]
        dep = deps.get(panel, {}).get(str(top))
        if dep is not None:
            draw_top_view(axes[i][3], dep, users, f"R = {top}: routes of '{routed}' (channel 0)")
    fig.suptitle(spec.get("title", ""))
    return save_figure(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ris", type=int, nargs="+", default=[1, 2, 4, 8], help="R values")
    parser.add_argument("--channels", type=int, default=16)
    parser.add_argument("--seed", type=int, default=1234)
    parser.add_argument("--users", type=int, default=4)
    parser.add_argument("--antennas", type=int, default=8)
    parser.add_argument("--elements", type=int, default=64)
    parser.add_argument("--out", default="runs/routing")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows, deployments = [], {}
    for R in sorted(args.ris):
        rows += coverage_rows(R, args.channels, args.seed, keep=deployments, users=args.users,
                              antennas=args.antennas, elements=args.elements)
    write_csv(Path(args.out) / "coverage.csv", FIELDS, rows)
    table = summary(rows)
    plot_routing(table, deployments, rows, Path(args.out) / "coverage.png")
    print(f"{'R':>3} {'scheme':<14} {'coverage >= 1 Gbps':>19} {'sum [Gbps]':>11} {'ms/ch':>8}  hops: users")
    for e in table:
        print(f"{e['num_ris']:>3} {e['scheme']:<14} {e['coverage']:>19.3f} {e['mean_sum_gbps']:>11.1f} "
              f"{e['ms_per_channel']:>8.0f}  {e['hops']}")
    print(f"\nrows: {Path(args.out) / 'coverage.csv'}, figure: {Path(args.out) / 'coverage.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
