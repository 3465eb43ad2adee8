"""Coverage of a RIS network: the share of users served at >= a throughput threshold, against the number of
deployed RISs R, for the schemes of a network (no RIS, the best fixed chain, the routers), and the hop counts of
the routes they choose.

    python -m ris_thz.experiments.routing --ris 1 2 4 8 --channels 16 --out runs/routing

For every R the scenario ``paper_network`` (its room, users and RIS element model; ``--users``, ``--antennas``,
``--elements`` set K, M, N) is sampled once with ``--seed`` and every scheme solves the same channels
(:func:`ris_thz.beamforming.solve`); per user its rate R_k (eq. sys_6 summands, on the exact network channel
:func:`ris_thz.system.network_channel`) times the bandwidth is its throughput. Writes ``coverage.csv`` (one row
per R x scheme x channel x user: throughput, hops) atomically and prints the summary table (coverage share, mean
sum rate, hop histogram, solve time per channel) and ``coverage.png`` (:func:`plot_routing`).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch

from ..beamforming import solve
from ..beamforming.base import composite_channel
from ..channel import ScenarioConfig, make_generator, sample_channels
from ..channel.plot import save_figure
from .scenario_plot import load_preset
from ..system import user_rates
from . import runner

SCHEMES = ("wmmse_no_ris", "fixed_chain", "route_single", "route")
FIELDS = ["num_ris", "scheme", "channel", "user", "throughput_gbps", "hops", "solve_time_ms"]


def network_scenario(num_ris: int, users: int = 4, antennas: int = 8, elements: int = 64) -> ScenarioConfig:
    """``scenario=paper_network`` (conf/scenario/paper_network.yaml) with R = ``num_ris`` RISs."""
    cfg = load_preset("paper_network", users=users, antennas=antennas, ris_elements=elements)
    return dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, num_ris=int(num_ris)))


def coverage_rows(num_ris: int, num_channels: int, seed: int = 1234, schemes=SCHEMES, solver_options=None,
                  keep: dict | None = None, **sizes) -> list[dict]:
    """One row per scheme x channel x user at R = ``num_ris`` (module doc); ``keep`` (a dict) receives the
    channels and every scheme's routes (for :func:`plot_routing`)."""
    cfg = network_scenario(num_ris, **sizes)
    channels = sample_channels(cfg, int(num_channels), generator=make_generator(int(seed)))
    noise = channels.noise_tensor()
    rows = []
    for scheme in schemes:
        bf = solve(scheme, channels, power=cfg.tx_power_w, seed=int(seed), **(solver_options or {}).get(scheme, {}))
        h = channels.w if bf.info.get("channel") == "direct" else composite_channel(channels, bf.phases)
        gbps = user_rates(h, bf.F, noise) * cfg.bandwidth_hz / 1e9  # [B, K]
        hops = bf.info.get("hops", torch.zeros_like(gbps, dtype=torch.long))
        ms = 1e3 * bf.time_per_channel_s
        if keep is not None:
            keep["channels"], keep.setdefault("routes", {})[scheme] = channels, bf.info.get("routes")
        for b in range(gbps.shape[0]):
            for k in range(gbps.shape[1]):
                rows.append({"num_ris": num_ris, "scheme": scheme, "channel": b, "user": k,
                             "throughput_gbps": float(gbps[b, k]), "hops": int(hops[b, k]), "solve_time_ms": ms})
    return rows


def summary(rows: list[dict], threshold_gbps: float = 1.0) -> list[dict]:
    """Per (R, scheme): coverage share (users >= ``threshold_gbps``), mean sum throughput over the channels (Gbps),
    hop histogram {hops: users}, ms per channel."""
    out = {}
    for r in rows:
        e = out.setdefault((r["num_ris"], r["scheme"]), {"num_ris": r["num_ris"], "scheme": r["scheme"], "users": 0,
                                                          "covered": 0, "total_gbps": 0.0, "channels": set(),
                                                          "hops": {}, "ms": r["solve_time_ms"]})
        e["users"] += 1
        e["covered"] += r["throughput_gbps"] >= threshold_gbps
        e["total_gbps"] += r["throughput_gbps"]
        e["channels"].add(r["channel"])
        e["hops"][r["hops"]] = e["hops"].get(r["hops"], 0) + 1
    return [{"num_ris": e["num_ris"], "scheme": e["scheme"], "coverage": e["covered"] / e["users"],
             "mean_sum_gbps": e["total_gbps"] / len(e["channels"]), "hops": dict(sorted(e["hops"].items())),
             "ms_per_channel": e["ms"]} for e in out.values()]


def write_csv(path: Path, rows: list[dict]) -> None:
    """``coverage.csv``: :func:`ris_thz.experiments.runner.write_csv` with this tool's columns."""
    runner.write_csv(path, FIELDS, rows)


def plot_routing(table: list[dict], kept: dict, path: Path, threshold_gbps: float = 1.0) -> Path:
    """PNG: coverage share vs R per scheme; the hop histogram of every scheme at the largest R; a top view of that
    deployment (walls, obstacles, BS, RISs with their normals, channel 0's users and the routes of ``route``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    schemes = list(dict.fromkeys(e["scheme"] for e in table))
    for scheme in schemes:
        pts = sorted((e["num_ris"], e["coverage"]) for e in table if e["scheme"] == scheme)
        axes[0].plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=scheme)
    axes[0].set(xlabel="deployed RISs R", ylabel=f"share of users >= {threshold_gbps:g} Gbps", xscale="log", ylim=(0, 1))
    axes[0].minorticks_off()
    axes[0].set_xticks(sorted({e["num_ris"] for e in table}), [str(r) for r in sorted({e["num_ris"] for e in table})])
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    top = max(e["num_ris"] for e in table)
    width = 0.8 / max(1, len(schemes))
    for i, scheme in enumerate(schemes):
        hist = next(e["hops"] for e in table if e["scheme"] == scheme and e["num_ris"] == top)
        axes[1].bar([h + i * width for h in hist], list(hist.values()), width=width, label=scheme)
    hops = sorted({h for e in table for h in e["hops"]})
    axes[1].set_xticks([h + 0.4 - width / 2 for h in hops], [str(h) for h in hops])
    axes[1].set(xlabel="hops of the assigned route", ylabel="users", title=f"R = {top}")
    axes[1].legend(fontsize=8)
    ax = axes[2]
    ch = kept["channels"]
    net, meta = ch.network, ch.meta
    for x1, y1, x2, y2 in meta["obstacles"].tolist():
        ax.plot([x1, x2], [y1, y2], "k-", lw=3)
    c, n = net.centres, net.normals
    ax.scatter([0], [0], marker="^", s=120, color="tab:blue", label="BS", zorder=3)
    ax.scatter(c[:, 0], c[:, 1], marker="s", s=70, color="tab:green", label="RIS", zorder=3)
    ax.quiver(c[:, 0], c[:, 1], n[:, 0], n[:, 1], color="tab:green", angles="xy", scale_units="xy", scale=1,
              width=0.004)
    users = net.user_positions[0].cpu()
    ax.scatter(users[:, 0], users[:, 1], color="tab:orange", s=25, label="users (channel 0)", zorder=3)
    routes = kept["routes"].get("route")
    for k in range(users.shape[0]):
        nodes = [] if routes is None else [int(r) for r in routes[0, k] if r >= 0]
        pts = [(0.0, 0.0)] + [tuple(c[r, :2].tolist()) for r in nodes] + [tuple(users[k, :2].tolist())]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "--" if nodes else ":", lw=1)
    ax.set(xlabel="x [m]", ylabel="y [m]", title="routes of `route` (dotted: no RIS route assigned)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8, loc="lower right")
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
    rows, kept = [], {}
    for R in sorted(args.ris):
        rows += coverage_rows(R, args.channels, args.seed, keep=kept, users=args.users, antennas=args.antennas,
                              elements=args.elements)
    write_csv(Path(args.out) / "coverage.csv", rows)
    plot_routing(summary(rows), kept, Path(args.out) / "coverage.png")
    print(f"{'R':>3} {'scheme':<14} {'coverage >= 1 Gbps':>19} {'sum [Gbps]':>11} {'ms/ch':>8}  hops: users")
    for e in summary(rows):
        print(f"{e['num_ris']:>3} {e['scheme']:<14} {e['coverage']:>19.3f} {e['mean_sum_gbps']:>11.1f} "
              f"{e['ms_per_channel']:>8.0f}  {e['hops']}")
    print(f"\nrows: {Path(args.out) / 'coverage.csv'}, figure: {Path(args.out) / 'coverage.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
