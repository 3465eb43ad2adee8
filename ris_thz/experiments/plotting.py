"""PNG figures drawn from a figure dir's CSV + ``figure.json`` only (never from in-memory results).

* ``distance``: throughput [Gbps] vs distance [m], log y axis, mean over channels with its 95 % CI band
  (:func:`ris_thz.evaluation.summarize`), the 1 Gbps coverage threshold, one subplot per panel; where a panel
  has ``method: policy`` curves, a vertical dash-dot line marks the policies' training distance (every other
  distance is out of distribution for them).
* ``steps``: instant reward (thin) and running-average reward (thick) vs training step, mean over seeds with
  the min-max range over seeds as band.
* ``cdf``: empirical CDF of the average reward, pooled over seeds, with the min-max envelope of the per-seed
  CDFs as band.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import torch

from ..channel.plot import save_figure
from ..evaluation import summarize
from .runner import load_figure, setting, slug


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def distance_summary(rows: list[dict]) -> dict[str, dict[str, list[dict]]]:
    """panel -> curve -> per-distance summaries (sorted by distance), via ris_thz.evaluation.summarize."""
    out: dict[str, dict[str, list[dict]]] = defaultdict(dict)
    by_panel: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_panel[r["panel"]].append({**r, "scheme": r["curve"]})
    for panel, prow in by_panel.items():
        per_curve: dict[str, list[dict]] = defaultdict(list)
        for s in summarize(prow):
            per_curve[s["scheme"]].append(s)
        for curve, items in per_curve.items():
            out[panel][curve] = sorted(items, key=lambda s: s["distance_m"])
    return out


def per_channel_matrix(rows: list[dict], panel: str, curve: str) -> tuple[list[float], torch.Tensor]:
    """(distances, [n_channels, D] throughput in Gbps) of one curve, for the coverage bootstrap."""
    cells = {(r["distance_m"], int(r["channel"])): r["throughput_gbps"] for r in rows
             if r["panel"] == panel and r["curve"] == curve}
    dists = sorted({d for d, _ in cells})
    chans = sorted({c for _, c in cells})
    x = torch.full((len(chans), len(dists)), float("nan"), dtype=torch.float64)
    for (d, c), v in cells.items():
        x[chans.index(c), dists.index(d)] = v
    return dists, x


def curve_colours(curves: list[str]) -> dict[str, str]:
    """Colour per curve: a "(reference)" curve takes the colour of the curve with the same setting (``"AO, N_i=128,
    K=4 (reference)"`` that of ``"DRL, N_i=128, K=4"``), every other curve the next colour of the cycle."""
    cycle = [f"C{i}" for i in range(10)]
    own = [c for c in curves if "(reference)" not in c]
    out = {c: cycle[i % len(cycle)] for i, c in enumerate(own)}
    by_setting = {setting(c): out[c] for c in own if "," in c}
    extra = len(own)
    for c in curves:
        if c not in out:
            if setting(c) in by_setting and "," in c:
                out[c] = by_setting[setting(c)]
            else:
                out[c] = cycle[extra % len(cycle)]
                extra += 1
    return out


def legend_columns(handles: dict, threshold_line, plt) -> list:
    """Legend handles for ``ncol=2`` (filled column by column): the curves in the left column, each one's
    "(reference)" partner (same colour) beside it in the right column, the threshold last (blank padding)."""
    own = [c for c in handles if "(reference)" not in c]
    refs = [c for c in handles if "(reference)" in c]
    partner = {c: next((r for r in refs if "," in r and setting(r) == setting(c)), None) for c in own}
    blank = plt.Line2D([], [], linestyle="none", label=" ")
    left, right = [handles[c] for c in own], [handles[partner[c]] if partner[c] else blank for c in own]
    rest = [r for r in refs if r not in partner.values()]
    left += [handles[r] for r in rest] + [threshold_line]
    right += [blank] * (len(rest) + 1)
    return left + right


def plot_distance(meta: dict, rows: list[dict], path: Path) -> Path:
    plt = _plt()
    fig_spec = meta["figure"]
    summary = distance_summary(rows)
    panels = [p["label"] for p in meta["panels"] if p["label"] in summary]
    ncols = min(2, len(panels))
    nrows = (len(panels) + ncols - 1) // ncols
    many = max(len(summary[p]) for p in panels) > 6  # legend in two columns below the axes
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.2 * ncols, (5.6 if many else 4.4) * nrows), squeeze=False)
    threshold = float(fig_spec.get("threshold_gbps", 1.0))
    policy = meta.get("policy") or {}
    policy_panels = {r["panel"] for r in rows if r.get("method") == "policy"}
    d_range = policy.get("distance_range_m")
    for ax, panel in zip(axes.flat, panels):
        if panel in policy_panels and d_range:  # trained over the axis: shade the training range
            ax.axvspan(float(d_range[0]), float(d_range[1]), color="0.85", alpha=0.25, lw=0)
        elif panel in policy_panels and "distance_m" in policy:
            ax.axvline(float(policy["distance_m"]), color="0.45", lw=0.8, ls="-.")
            ax.annotate(f"DRL policies trained at d = {float(policy['distance_m']):g} m", fontsize=6, color="0.3",
                        xy=(float(policy["distance_m"]), 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -4), textcoords="offset points", rotation=90, rotation_mode="anchor",
                        ha="right", va="top")  # reads upwards, hanging right of the line from the top
        colours = curve_colours(list(summary[panel]))
        handles = {}
        for curve, items in summary[panel].items():
            d = [s["distance_m"] for s in items]
            m = torch.tensor([s["mean_throughput_gbps"] for s in items])
            ci = torch.tensor([s["ci95_throughput_gbps"] for s in items])
            style = "--" if "reference" in curve or "without RIS" in curve else "-"
            (line,) = ax.plot(d, m.tolist(), style, marker="s" if "reference" in curve else "o", ms=3,
                              color=colours[curve], label=curve)
            handles[curve] = line
            lo = (m - ci).clamp_min(1e-6)
            ax.fill_between(d, lo.tolist(), (m + ci).tolist(), color=line.get_color(), alpha=0.2, lw=0)
        thr_line = ax.axhline(threshold, color="k", lw=0.8, ls=":", label=f"{threshold:g} Gbps (coverage threshold)")
        ax.set_yscale("log")
        ax.set_xlabel("transmission distance d [m]")
        ax.set_ylabel("total throughput [Gbps]")
        ax.set_title(panel, fontsize=9)
        ax.grid(alpha=0.3, which="both")
        if many:
            hs = legend_columns(handles, thr_line, plt)
            ax.legend(hs, [h.get_label() for h in hs], fontsize=7, ncol=2, loc="upper center",
                      bbox_to_anchor=(0.5, -0.14), frameon=False)
        else:
            ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    n = int(max(r["channel"] for r in rows)) + 1
    if policy_panels and d_range:
        note = f"; DRL: one held-out policy per curve trained over {float(d_range[0]):g}-{float(d_range[1]):g} m"
    elif policy_panels and "distance_m" in policy:
        note = (f"; DRL: one held-out policy per curve trained at {float(policy['distance_m']):g} m, other distances "
                "out of distribution")
    else:
        note = ""
    fig.suptitle(f"{fig_spec['title']}\n(mean over {n} channels, band: 95 % CI; scale={meta['scale']}{note})",
                 fontsize=10)
    return save_figure(fig, path)


def steps_series(rows: list[dict], key: str) -> dict[str, dict[str, tuple[list[int], torch.Tensor]]]:
    """panel -> curve -> (steps, [seeds, steps] values of ``key``), truncated to the common step range."""
    acc: dict[tuple[str, str], dict[int, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        acc[(r["panel"], r["curve"])][int(r["seed"])][int(r["step"])] = r[key]
    out: dict[str, dict[str, tuple[list[int], torch.Tensor]]] = defaultdict(dict)
    for (panel, curve), seeds in acc.items():
        common = sorted(set.intersection(*(set(s) for s in seeds.values())))
        vals = torch.tensor([[seeds[s][t] for t in common] for s in sorted(seeds)], dtype=torch.float64)
        out[panel][curve] = (common, vals)
    return out


def plot_steps(meta: dict, rows: list[dict], path: Path) -> Path:
    plt = _plt()
    spec = meta["figure"]
    avg = steps_series(rows, "average_reward")
    inst = steps_series(rows, "reward")
    panels = list(avg)
    fig, axes = plt.subplots(1, len(panels), figsize=(7.0 * len(panels), 4.6), squeeze=False)
    show_instant = spec["name"] != "fig_lr"  # the paper's learning-rate figure shows average rewards only
    for ax, panel in zip(axes.flat, panels):
        for curve, (steps, v) in avg[panel].items():
            (line,) = ax.plot(steps, v.mean(0).tolist(), lw=2, label=f"{curve}: average reward")
            if v.shape[0] > 1:
                ax.fill_between(steps, v.min(0).values.tolist(), v.max(0).values.tolist(), color=line.get_color(),
                                alpha=0.2, lw=0)
            if show_instant:
                s_i, vi = inst[panel][curve]
                ax.plot(s_i, vi.mean(0).tolist(), lw=0.6, alpha=0.6, color=line.get_color(),
                        label=f"{curve}: instant reward")
        ax.set_xlabel("training step t (one step = all online channels once)")
        ax.set_ylabel("reward = sum rate [bit/s/Hz]")
        ax.set_title(panel, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    nseeds = len({int(r["seed"]) for r in rows})
    fig.suptitle(f"{spec['title']}\n(mean over {nseeds} seed(s); band: min-max over seeds; scale={meta['scale']})",
                 fontsize=10)
    return save_figure(fig, path)


def ecdf(values: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Empirical CDF of ``values`` [n] at ``grid`` [G] (batched: values [S, n] -> [S, G])."""
    return (values.unsqueeze(-1) <= grid).double().mean(dim=-2)


def plot_cdf(meta: dict, rows: list[dict], path: Path) -> Path:
    plt = _plt()
    spec = meta["figure"]
    series = steps_series(rows, "average_reward")
    panels = list(series)
    fig, axes = plt.subplots(1, len(panels), figsize=(7.0 * len(panels), 4.6), squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        for curve, (_, v) in series[panel].items():
            grid = torch.linspace(float(v.min()), float(v.max()), 200, dtype=torch.float64)
            pooled = ecdf(v.reshape(-1), grid)
            (line,) = ax.plot(grid.tolist(), pooled.tolist(), label=curve)
            if v.shape[0] > 1:
                per_seed = ecdf(v, grid)  # [seeds, G]
                ax.fill_between(grid.tolist(), per_seed.min(0).values.tolist(), per_seed.max(0).values.tolist(),
                                color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel("average reward [bit/s/Hz]")
        ax.set_ylabel("CDF")
        ax.set_title(panel, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"{spec['title']}\n(samples: average reward at every training step; band: min-max of per-seed "
                 f"CDFs; scale={meta['scale']})", fontsize=10)
    return save_figure(fig, path)


# ---- sweep panels (``x_key``: sum rate vs phase bits / CSI NMSE at one distance) -------------------
def sweep_x(value: str) -> float:
    """The x position of a label value: a number, ``inf`` (continuous phases) -> +inf."""
    return float("inf") if value.strip().lower() in ("inf", "infinity") else float(value)


def sweep_summary(meta: dict, rows: list[dict]) -> dict[str, dict[str, list[dict]]]:
    """panel -> curve family -> [{x (label value text), value (float), mean / ci95 sum rate}] sorted by x, for the
    panels with an ``x_key`` (the curve label's ``x_key=value``; every distance of the panel pooled: one)."""
    from .runner import family, label_values

    keys = {p["label"]: p.get("x_key") for p in meta["figure"].get("panels", []) if p.get("x_key")}
    out: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for panel, curves in distance_summary(rows).items():
        if panel not in keys:
            continue
        for curve, items in curves.items():
            x = label_values(curve).get(keys[panel])
            if x is None:
                continue
            n = sum(s["n"] for s in items)
            mean = sum(s["mean_sum_rate"] * s["n"] for s in items) / n
            out[panel][family(curve)].append({"x": x, "value": sweep_x(x), "mean_sum_rate": mean, "n": n,
                                              "ci95_sum_rate": max(s["ci95_sum_rate"] for s in items)})
    return {p: {f: sorted(v, key=lambda e: e["value"]) for f, v in fams.items()} for p, fams in out.items()}


def plot_sweep(meta: dict, rows: list[dict], path: Path) -> Path:
    """Mean sum rate [bit/s/Hz] (95 % CI bars) vs the panel's ``x_key`` value, one line per curve family; an
    ``inf`` value (continuous phases) is drawn one step right of the largest finite one, labelled inf."""
    plt = _plt()
    spec = meta["figure"]
    summary = sweep_summary(meta, rows)
    panels = [p for p in spec["panels"] if p["label"] in summary]
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 4.6), squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        fams = summary[panel["label"]]
        finite = sorted({e["value"] for v in fams.values() for e in v if math.isfinite(e["value"])})
        step = (finite[-1] - finite[-2]) if len(finite) > 1 else 1.0
        pos = lambda v: v if math.isfinite(v) else (finite[-1] + step if finite else 0.0)  # noqa: E731
        ticks = {}
        for fam, items in fams.items():
            xs = [pos(e["value"]) for e in items]
            ticks.update({pos(e["value"]): e["x"] for e in items})
            style = "--" if fam.startswith("ZF") else "-"
            ax.errorbar(xs, [e["mean_sum_rate"] for e in items], yerr=[e["ci95_sum_rate"] for e in items],
                        fmt=style, marker="o", ms=4, capsize=3, label=fam)
        ax.set_xticks(sorted(ticks), [ticks[t] for t in sorted(ticks)])
        ax.set_xlabel(panel.get("x_key", ""))
        ax.set_ylabel("sum rate [bit/s/Hz]")
        ax.set_title(panel["label"], fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    d = sorted({float(r["distance_m"]) for r in rows})
    fig.suptitle(f"{spec['title']}\n(mean over channels, 95 % CI; d = {', '.join(f'{x:g}' for x in d)} m; "
                 f"scale={meta['scale']})", fontsize=10)
    return save_figure(fig, path)


def plot_wideband(meta: dict, rows: list[dict], path: Path) -> Path:
    """``kind: wideband``: :func:`ris_thz.experiments.wideband.plot_wideband_figure`."""
    from .wideband import plot_wideband_figure

    return plot_wideband_figure(meta, rows, path)


def plot_raytraced(meta: dict, rows: list[dict], path: Path) -> Path:
    """``kind: raytraced``: :func:`ris_thz.experiments.raytraced.plot_raytraced_figure`."""
    from .raytraced import plot_raytraced_figure

    return plot_raytraced_figure(meta, rows, path)


def plot_routing(meta: dict, rows: list[dict], path: Path) -> Path:
    """``kind: routing``: :func:`ris_thz.experiments.routing.plot_routing_figure`."""
    from .routing import plot_routing_figure

    return plot_routing_figure(meta, rows, path)


PLOTTERS = {"distance": plot_distance, "steps": plot_steps, "cdf": plot_cdf, "wideband": plot_wideband,
            "raytraced": plot_raytraced, "routing": plot_routing}


def plot_figure(fig_dir: Path) -> Path:
    """Re-draw ``<fig_dir>/<name>.png`` from the files in ``fig_dir``."""
    meta, rows = load_figure(fig_dir)
    name = meta["figure"]["name"]
    plotter = PLOTTERS[meta["figure"]["kind"]]
    if any(p.get("x_key") for p in meta["figure"].get("panels", [])):  # sweep panels (fig_hardware)
        plotter = plot_sweep
    return plotter(meta, rows, Path(fig_dir) / f"{slug(name)}.png")
