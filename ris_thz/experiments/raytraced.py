"""fig_raytraced: throughput vs user position along a line through a ray-traced scene (Sionna RT), for no RIS,
one RIS hop and two hops, with a top view of the scene, the BS, the RISs and the traced paths.

What is traced and what is modelled: every channel entry (BS -> RIS 1, RIS i -> RIS i+1, RIS I -> users, BS ->
users, per antenna and RIS element) is a Sionna RT trace of ``scenario=raytraced``
(:mod:`ris_thz.channel.raytrace.trace`: specular reflections off the scene's buildings up to
``raytrace.max_depth``, the ITU-R P.2040-4 materials, molecular absorption on every path); the RIS panels are
points, not scene objects, and their element gain is the panel's ``scenario.element_model`` applied to each path
(isotropic: the paper's per-hop Friis; aperture: 4 pi A cos theta / lambda^2). The cascade, the precoder and the
phases are the project's (``system.cascaded_channel``, the classical solvers). One user at a time (K = 1): the
realisation b of the trace is the user standing at position b of ``figure.raytraced`` 's line, so a curve is the
single-user rate along the line.

Files (the plot and the report read only these and ``figure.json``): ``raytraced.csv`` (one row per panel x
curve x position), ``scene.csv`` (the buildings' footprints), ``devices.csv`` (BS antennas, RIS elements and user
positions of every curve, scene coordinates), ``paths.csv`` (the traced paths between the device centres: BS ->
users, and per RIS curve BS -> RIS 1 -> ... -> RIS I -> users; one row per vertex). The figure needs the
``raytrace`` extra, so it is not part of ``make figures``' default set (:data:`ris_thz.experiments.suite.EXTRA_FIGURES`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from ..channel import tx_power_w
from ..channel.config import as_scenario_config
from ..config import resolve_device
from ..evaluation import heldout_channels, heldout_seed, run_schemes
from ..rundir import write_text_atomic

CSV_FIELDS = ["panel", "curve", "method", "position", "x_m", "y_m", "z_m", "los", "sum_rate", "throughput_gbps",
              "solve_time_ms"]
SCENE_FIELDS = ["object", "material", "x_min", "x_max", "y_min", "y_max", "height_m"]
DEVICE_FIELDS = ["panel", "curve", "device", "index", "x_m", "y_m", "z_m"]
PATH_FIELDS = ["panel", "curve", "link", "rx", "path", "los", "gain_db", "vertex", "x_m", "y_m", "z_m"]
# checkpoint: a trained run (dir or .pt) of the curves' sizes; its `method: policy` curves are skipped when null
DEFAULTS = {"start_m": [22.0, 0.0, 0.0], "stop_m": [22.0, 38.0, 0.0], "positions": 20, "checkpoint": None}
TOP_VIEW_VERSION = 2  # of the cached top view (scene.csv / devices / paths of one trace); a change recomputes it
NO_RIS = "zf_no_ris"  # the no-RIS curve's scheme: it reads the direct link only


def options(fig) -> dict:
    """``figure.raytraced`` over :data:`DEFAULTS`; ValueError naming the key when out of range."""
    spec = {**DEFAULTS, **dict(fig.get("raytraced") or {})}
    unknown = sorted(set(spec) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"figure.raytraced: unknown key(s) {unknown}; allowed: {sorted(DEFAULTS)}")
    for key in ("start_m", "stop_m"):
        value = list(spec[key])
        if len(value) != 3 or not all(math.isfinite(float(x)) for x in value):
            raise ValueError(f"figure.raytraced.{key}: must be [x, y, z] finite (m, layout coordinates), got {value}")
    if spec["checkpoint"] is not None and not Path(str(spec["checkpoint"])).exists():
        raise ValueError(f"figure.raytraced.checkpoint: {spec['checkpoint']!r} does not exist (a training run dir "
                         "or its checkpoint.pt; null: no learned curve)")
    if not isinstance(spec["positions"], int) or spec["positions"] < 2:
        raise ValueError(f"figure.raytraced.positions: must be an integer >= 2, got {spec['positions']!r}")
    return spec


def line_positions(spec: dict) -> list[list[float]]:
    """``positions`` points evenly spaced from ``start_m`` to ``stop_m`` (both included), layout coordinates, m."""
    start, stop, n = torch.tensor(spec["start_m"], dtype=torch.float64), torch.tensor(spec["stop_m"],
                                                                                     dtype=torch.float64), spec["positions"]
    t = torch.linspace(0.0, 1.0, n, dtype=torch.float64)[:, None]
    return (start + t * (stop - start)).tolist()


def require_ray_tracer(name: str = "fig_raytraced") -> None:
    """One-line ValueError when the ``raytrace`` extra (sionna-rt) is not installed."""
    import importlib.util

    if importlib.util.find_spec("sionna") is None or importlib.util.find_spec("sionna.rt") is None:
        raise ValueError(f"only: {name} needs the raytrace extra (sionna-rt), which is not installed here; "
                         "install it with make install-raytrace")


def position_overrides(fig) -> list[str]:
    """What every (panel, curve) of the figure adds: one user (K = 1) at each line position, all held out."""
    users = line_positions(options(fig))
    return ["users=1", f"scenario.raytrace.user_positions_m={users}", "scenario.channel_set.heldout_fraction=1.0"]


def count_units(fig, task_list) -> int:
    return len(task_list)


def run_raytraced(plan, out: Path, bar, *, compose, save_point_config, write_csv) -> list[dict]:
    """raytraced.csv rows of every (panel, curve); writes ``scene.csv``, ``devices.csv``, ``paths.csv`` (the
    runner's helpers are passed in: :mod:`.runner` imports this module)."""
    require_ray_tracer(plan.cfg.figure.name)
    cfg = plan.cfg
    fig = cfg.figure
    device = resolve_device(cfg.device)
    solver_options = dict(fig.solver_options) if fig.solver_options else {}
    extra = position_overrides(fig)
    n, checkpoint = options(fig)["positions"], options(fig)["checkpoint"]
    rows: list[dict] = []
    geometry: dict[str, dict] = {}  # per trace (cache key): the devices and the traced paths of its curve
    for task in plan.tasks:
        panel, curve = task.panel, task.curve
        if curve.method == "policy" and checkpoint is None:  # the learned curve needs figure.raytraced.checkpoint
            bar.update(1)
            continue
        bar.set_postfix_str(f"{panel.label[:30]} | {curve.label[:28]}")
        pcfg = compose(list(task.overrides) + extra)
        save_point_config(out, panel, curve, pcfg)
        sc = as_scenario_config(pcfg.scenario)
        seed = heldout_seed(pcfg)
        channels = heldout_channels(sc, n, seed, device)  # traced once per configuration, then the cache
        top = top_view(sc)
        if top["key"] not in geometry or curve.method != NO_RIS:  # a shared trace is drawn as its RIS curve's
            geometry[top["key"]] = {**top, "panel": panel.label, "curve": curve.label}
        if curve.method == "policy":  # the checkpoint's single deterministic action on these channels
            from ..training.policy import policy_rows

            new = policy_rows(checkpoint, channels, label="policy", bandwidth_hz=sc.bandwidth_hz, distance_m=None,
                              refine_steps=1, noise_sigma=0.0)
        else:
            new = run_schemes(channels, [curve.method], power=tx_power_w(sc), bandwidth_hz=sc.bandwidth_hz,
                              solver_options=solver_options, seed=seed)
        users = top["devices"]["user"]
        for r in new:
            b = int(r["channel"])
            x, y, z = users[b]
            rows.append({**r, "panel": panel.label, "curve": curve.label, "method": curve.method, "position": b,
                         "x_m": x, "y_m": y, "z_m": z, "los": int(top["los"][b])})
        bar.update(1)
    write_geometry(out, list(geometry.values()), write_csv)
    return rows


def top_view(sc) -> dict:
    """The devices (scene coordinates) and the traced paths between their centres of the raytraced scenario
    ``sc``, with the per-position LoS flag of the direct link; cached beside the trace's channel-set file."""
    from ..channel.io import cached_channel_set
    from ..channel.sources import raytrace_path, trace_key

    key = trace_key(sc)
    cache = raytrace_path(sc).with_suffix(".top_view.json")
    if cache.is_file():
        held = json.loads(cache.read_text())
        if held.get("key") == key and held.get("version") == TOP_VIEW_VERSION:
            return held
    positions = cached_channel_set(raytrace_path(sc)).positions
    I = int(sc.num_hops)
    devices = {"bs": positions["bs_positions_m"].tolist(), "user": positions["user_positions_m"].reshape(-1, 3).tolist()}
    for i in range(I):
        devices[f"ris_{i + 1}"] = positions[f"ris_positions_m_{i + 1}"].tolist()
    centres = [positions["bs_positions_m"].mean(0)] + [positions[f"ris_positions_m_{i + 1}"].mean(0) for i in range(I)]
    users = positions["user_positions_m"].reshape(-1, 3)
    from ..channel.raytrace.trace import import_sionna_rt, load_scene, path_polylines, scene_footprints

    rt = import_sionna_rt()
    scene, _ = load_scene(rt, sc)
    links = {"bs-user": path_polylines(rt, scene, centres[0].numpy(), users.numpy(), sc)}
    for i in range(I):
        name = ("bs" if i == 0 else f"ris_{i}") + f"-ris_{i + 1}"
        links[name] = path_polylines(rt, scene, centres[i].numpy(), centres[i + 1][None].numpy(), sc)
    if I:
        links[f"ris_{I}-user"] = path_polylines(rt, scene, centres[-1].numpy(), users.numpy(), sc)
    los = [any(p["los"] for p in links["bs-user"] if p["rx"] == b) for b in range(len(users))]
    held = {"key": key, "version": TOP_VIEW_VERSION, "devices": devices, "links": links, "los": los, "scene": scene_footprints(rt, sc)}
    write_text_atomic(cache, json.dumps(held))
    return held


def write_geometry(out: Path, views: list[dict], write_csv) -> None:
    """scene.csv, devices.csv and paths.csv of the figure (:func:`top_view` of every distinct trace)."""
    write_csv(out / "scene.csv", SCENE_FIELDS, views[0]["scene"] if views else [])
    devices, paths = [], []
    for v in views:
        for kind, points in v["devices"].items():
            devices += [{"panel": v["panel"], "curve": v["curve"], "device": kind, "index": j, "x_m": p[0], "y_m": p[1], "z_m": p[2]}
                        for j, p in enumerate(points)]
        for link, polylines in v["links"].items():
            for p in polylines:
                paths += [{"panel": v["panel"], "curve": v["curve"], "link": link, "rx": p["rx"], "path": p["path"], "los": int(p["los"]),
                           "gain_db": p["gain_db"], "vertex": j, "x_m": q[0], "y_m": q[1], "z_m": q[2]}
                          for j, q in enumerate(p["vertices"])]
    write_csv(out / "devices.csv", DEVICE_FIELDS, devices)
    write_csv(out / "paths.csv", PATH_FIELDS, paths)


# ---- summaries, plot, report -----------------------------------------------------------------------------
def curve_series(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """panel -> curve -> {"position": [...], "y_m": [...], "gbps": [...], "los": [...]} in position order."""
    out: dict[str, dict[str, dict]] = {}
    for r in sorted(rows, key=lambda r: r["position"]):  # panels and curves in the figure's order
        s = out.setdefault(r["panel"], {}).setdefault(r["curve"], {"position": [], "along_m": [], "gbps": [],
                                                                   "rate": [], "los": []})
        for k, v in (("position", r["position"]), ("along_m", along_line(rows, r)),
                     ("gbps", r["throughput_gbps"]), ("rate", r["sum_rate"]), ("los", r["los"])):
            s[k].append(v)
    return out


def along_line(rows: list[dict], row: dict) -> float:
    """Distance (m) of ``row``'s user position from the line's first position (position 0 of its curve)."""
    first = next(r for r in rows if r["panel"] == row["panel"] and r["curve"] == row["curve"] and r["position"] == 0)
    return math.dist((row["x_m"], row["y_m"], row["z_m"]), (first["x_m"], first["y_m"], first["z_m"]))


def ris_gains(rows: list[dict]) -> list[dict]:
    """Per panel and RIS curve: its mean throughput gain over the panel's no-RIS curve where the BS is in LoS
    and where it is not (Gbps, and the largest gain at one position)."""
    out = []
    for panel, curves in curve_series(rows).items():
        base = next((s for c, s in curves.items() if any(r["method"] == NO_RIS and r["curve"] == c for r in rows)),
                    None)
        if base is None:
            continue
        for curve, s in curves.items():
            if s is base:
                continue
            gain = [a - b for a, b in zip(s["gbps"], base["gbps"])]
            row = {"panel": panel, "curve": curve}
            for name, flag in (("los", 1), ("blocked", 0)):
                g = [x for x, los in zip(gain, s["los"]) if int(los) == flag]
                row[name] = (sum(g) / len(g), len(g)) if g else (math.nan, 0)
            row["max"] = max(gain)
            row["base_blocked"] = _mean([x for x, los in zip(base["gbps"], base["los"]) if not int(los)])
            out.append(row)
    return out


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values) if values else math.nan


def plot_raytraced_figure(meta: dict, rows: list[dict], path: Path) -> Path:
    """Left: the top view (the buildings of scene.csv; the BS, the RISs, the user positions and the traced paths
    of the first panel's curves: grey BS -> users, coloured the RIS chain of each curve); right, one axis per
    panel: throughput vs the user's distance along the line, positions without LoS to the BS shaded."""
    import csv

    import matplotlib

    matplotlib.use("Agg")  # as plotting._plt (that module imports this one)
    import matplotlib.pyplot as plt

    fig_dir = Path(path).parent

    def read(name):
        with open(fig_dir / name, newline="") as fh:
            return list(csv.DictReader(fh))

    series = curve_series(rows)
    panels = list(series)
    colours = {c: f"C{i % 10}" for i, c in enumerate(dict.fromkeys(c for p in panels for c in series[p]))}
    fig, axes = plt.subplots(1, 1 + len(panels), figsize=(6.0 + 4.6 * len(panels), 5.2), squeeze=False)
    ax = axes[0][0]
    devices, paths = read("devices.csv"), read("paths.csv")
    shown = devices[0]["panel"] if devices else None
    devices = [d for d in devices if d["panel"] == shown]
    paths = [p for p in paths if p["panel"] == shown]
    xs = [float(d["x_m"]) for d in devices] or [0.0]
    ys = [float(d["y_m"]) for d in devices] or [0.0]
    pad = 12.0
    limits = (min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad)
    for b in read("scene.csv"):
        x0, x1, y0, y1 = (float(b[k]) for k in ("x_min", "x_max", "y_min", "y_max"))
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.82", zorder=0))
        cx, cy = min(max((x0 + x1) / 2, limits[0] + 4), limits[1] - 4), min(max((y0 + y1) / 2, limits[2] + 2),
                                                                             limits[3] - 2)
        if x0 < limits[1] and x1 > limits[0] and y0 < limits[3] and y1 > limits[2]:
            ax.text(cx, cy, b["material"], ha="center", va="center", fontsize=7, color="0.35")
    curves = list(dict.fromkeys(d["curve"] for d in devices))
    for curve in curves:
        groups: dict[tuple, list] = {}
        for p in paths:
            if p["curve"] == curve and (p["link"] != "bs-user" or curve == curves[0]):
                groups.setdefault((p["link"], p["rx"], p["path"]), []).append((float(p["x_m"]), float(p["y_m"])))
        for (link, _, _), pts in groups.items():
            grey = link == "bs-user"
            ax.plot(*zip(*pts), color="0.45" if grey else colours.get(curve, "C0"), lw=0.5 if grey else 0.8,
                    alpha=0.5, zorder=1)
        ris = [d for d in devices if d["curve"] == curve and d["device"].startswith("ris")]
        for kind in dict.fromkeys(d["device"] for d in ris):
            pts = [(float(d["x_m"]), float(d["y_m"])) for d in ris if d["device"] == kind]
            ax.plot(_mean(x for x, _ in pts), _mean(y for _, y in pts), "s", color=colours.get(curve, "C0"), ms=6,
                    zorder=3)
    first = [d for d in devices if d["curve"] == (curves[0] if curves else None)]
    bs = [d for d in first if d["device"] == "bs"]
    users = sorted((d for d in first if d["device"] == "user"), key=lambda d: int(d["index"]))
    if bs:
        ax.plot(_mean(float(d["x_m"]) for d in bs), _mean(float(d["y_m"]) for d in bs), "k^", ms=9, label="BS", zorder=4)
    los = {int(r["position"]): int(r["los"]) for r in rows}
    for flag, colour, label in ((1, "tab:green", "user, BS in LoS"), (0, "tab:red", "user, no LoS")):
        pts = [(float(u["x_m"]), float(u["y_m"])) for j, u in enumerate(users) if los.get(j, 1) == flag]
        if pts:
            ax.plot(*zip(*pts), "o", ms=4, color=colour, label=label, zorder=4, ls="none")
    ax.set_xlim(*limits[:2])
    ax.set_ylim(*limits[2:])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"top view ({shown}): buildings, BS, RISs (squares),\ntraced paths between the device centres "
                 "(grey: BS -> users)", fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    for k, panel in enumerate(panels, start=1):
        ax = axes[0][k]
        for curve, s in series[panel].items():
            ax.plot(s["along_m"], s["gbps"], marker="o", ms=3, label=curve, color=colours[curve])
        first_curve = next(iter(series[panel].values()))
        step = (first_curve["along_m"][1] - first_curve["along_m"][0]) if len(first_curve["along_m"]) > 1 else 1.0
        for x, flag in zip(first_curve["along_m"], first_curve["los"]):
            if not int(flag):
                ax.axvspan(x - step / 2, x + step / 2, color="0.9", zorder=0, lw=0)
        ax.set_xlabel("user's distance along the line [m] (shaded: no LoS to the BS)")
        ax.set_ylabel("throughput [Gbps]")
        ax.set_title(panel, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(meta["figure"].get("title", ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def assess_raytraced(meta: dict, rows: list[dict]) -> list[dict]:
    """Claims from the data: where the direct link is blocked the RIS raises the rate (by how much, per panel
    and curve), and in LoS it adds little."""
    out = []
    for g in ris_gains(rows):
        blocked, n_blocked = g["blocked"]
        los, n_los = g["los"]
        if not n_blocked:
            out.append(_claim(f"[{g['panel']}] {g['curve']} raises the throughput where the BS is not in LoS",
                              "every position is in LoS of the BS", "not testable"))
            continue
        relative = blocked / g["base_blocked"] if g["base_blocked"] > 0 else math.inf
        verdict = "holds" if relative >= 0.1 else "partly" if blocked > 1e-3 else "does not hold"
        out.append(_claim(f"[{g['panel']}] {g['curve']} raises the throughput where the BS is not in LoS "
                          "(here: by >= 10 % of the no-RIS rate)",
                          f"{blocked:+.3f} Gbps on average over {n_blocked} blocked positions (no RIS there: "
                          f"{g['base_blocked']:.2f} Gbps, {100 * relative:.1f} %); {los:+.3f} Gbps over {n_los} "
                          f"positions in LoS; at most {g['max']:+.3f} Gbps", verdict))
    return out


def _claim(claim: str, ours: str, verdict: str) -> dict:  # a REPORT.md claim row (as report._claim)
    return {"claim": claim, "ours": ours, "verdict": verdict}


def table_lines(meta: dict, rows: list[dict]) -> list[str]:
    """REPORT.md: what is traced and what is modelled, and the mean throughput per curve in and out of LoS."""
    spec = meta["figure"]
    line = options_text(spec)
    lines = ["", f"**What is traced and what is modelled.** {line}", "",
             "| panel | curve | mean Gbps, BS in LoS | mean Gbps, no LoS | positions (LoS / blocked) |",
             "|---|---|---|---|---|"]
    for panel, curves in curve_series(rows).items():
        for curve, s in curves.items():
            los = [x for x, f in zip(s["gbps"], s["los"]) if int(f)]
            nlos = [x for x, f in zip(s["gbps"], s["los"]) if not int(f)]
            lines.append(f"| {panel} | {curve} | {_mean(los):.3f} | {_mean(nlos):.3f} | {len(los)} / {len(nlos)} |")
    return lines


def options_text(spec: dict) -> str:
    o = {**DEFAULTS, **(spec.get("raytraced") or {})}
    return (f"Sionna RT traces every BS antenna, RIS element and user position (one user at a time, "
            f"{o['positions']} positions from {o['start_m']} to {o['stop_m']} m in layout coordinates) per hop; the "
            "buildings reflect (specular, ITU-R P.2040-4 materials), the RIS panels are points that neither block "
            "nor scatter, their element gain is the panel's element model applied to each traced path, molecular "
            "absorption is applied on every path length. Modelled, not traced: the cascade through the RISs "
            "(system.cascaded_channel), the precoder and the phases (the classical solvers), the noise. The top "
            "view's paths are traced between the device centres (the channels are traced per element).")
