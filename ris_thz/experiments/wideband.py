"""Figure ``fig_wideband``: throughput and coverage range at 1 Gbps vs bandwidth and vs N_i for a
frequency-flat RIS designed at the carrier, the wideband design, the true-time-delay RIS and a per-subcarrier
(frequency-selective) bound, all with OFDM precoders; does the paper's 12 GHz narrowband assumption hold?

Each panel is a setting (Hydra overrides); each curve a design (``method``, :data:`METHODS`). Per panel, per
bandwidth and distance, one seeded wideband channel set (:func:`ris_thz.channel.wideband.sample_wideband`, the
same draws for every curve) is solved with :func:`ris_thz.beamforming.wideband.solve_wideband`; the centre AO is
shared by the designs that start from it. Settings live in ``figure.wideband`` (``bandwidths_ghz``,
``subcarriers``, ``distances``, ``ref_distance``, ``ref_bandwidth_ghz``, ``ris_elements``).

``method: policy`` curves (:data:`POLICY`): one held-out policy per (panel, curve), trained on the wideband reward
(the env's band rate, :class:`ris_thz.envs.RISEnv` with ``subcarriers`` S) at the panel's setting, the reference
bandwidth and distance, with ``figure.policy.overrides`` (the learner) and ``figure.policy.scales[scale]`` (its
budget); its single deterministic action (one forward pass) is then scored on every bandwidth / distance point's
channels, the same draws as the designs (points of the N_i sweep with another N_i than the policy's are skipped:
a policy is built for one N_i). ``solve_time_ms`` is the evaluation's wall time per channel (env set-up included).
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import torch

from ..beamforming import solve
from ..beamforming.wideband import solve_wideband
from ..channel import as_scenario_config, make_generator, tx_power_w
from ..channel.wideband import sample_wideband
from .coverage import ABOVE, NEVER, coverage_range

METHODS = {
    "center": dict(design="center"),
    "center_shared": dict(design="center", precoder="shared"),
    "wideband": dict(design="wideband"),
    "ttd": dict(design="center", ris_ttd=True),
    "per_subcarrier": dict(design="per_subcarrier"),
}
CSV_NAME = "wideband.csv"
CSV_FIELDS = ["panel", "curve", "method", "sweep", "bandwidth_ghz", "ris_elements", "distance_m", "channel",
              "sum_rate", "throughput_gbps", "solve_time_ms"]
POLICY = "policy"  # the learned curve's method (ris_thz.experiments.runner.POLICY)
DEFAULTS = dict(bandwidths_ghz=[1.0, 3.0, 6.0, 12.0, 24.0], subcarriers=8, distances=[10.0, 100.0, 400.0, 1600.0],
                ref_distance=10.0, ref_bandwidth_ghz=12.0, ris_elements=[], wideband_iters=10, wmmse_iters=30,
                extra_starts=[])


def settings(fig) -> dict:
    """``figure.wideband`` over :data:`DEFAULTS`."""
    from omegaconf import DictConfig, OmegaConf

    raw = fig.get("wideband", {}) or {}
    out = dict(DEFAULTS)
    out.update(OmegaConf.to_container(raw, resolve=True) if isinstance(raw, DictConfig) else dict(raw))
    unknown = sorted(set(out) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"figure.wideband: unknown key(s) {unknown}; accepted: {sorted(DEFAULTS)}")
    return out


def count_units(fig, task_list) -> int:
    """Channel sets solved (progress bar); ``task_list`` = ``runner.tasks(fig)`` (this module does not import the
    runner: it imports this one)."""
    s = settings(fig)
    panels = {panel.label for _, panel, _ in task_list}
    policies = sum(curve.method == POLICY for _, _, curve in task_list)  # one training run each
    return len(panels) * (len(s["bandwidths_ghz"]) * len(s["distances"]) + len(s["ris_elements"])) + policies


def points(s: dict) -> list[tuple[str, float, int | None, float]]:
    """(sweep, bandwidth GHz, N_i or None = the panel's, distance m) of one panel."""
    pts = [("bandwidth", float(b), None, float(d)) for b in s["bandwidths_ghz"] for d in s["distances"]]
    ref_bw, ref_d = float(s["ref_bandwidth_ghz"]), float(s["ref_distance"])
    pts += [("ris_elements", ref_bw, int(n), ref_d) for n in s["ris_elements"]]
    return pts


def run_wideband(base: list[str], cfg, out: Path, bar, *, compose, save_point_config, task_list,
                 pbase: list[str] | None = None, policy_helpers: tuple | None = None) -> list[dict]:
    """Solve every (panel, point, curve) of the figure; one CSV row per channel. ``compose``,
    ``save_point_config`` and ``task_list`` (= ``tasks(fig)``) come from :mod:`.runner`, which imports this module;
    ``pbase``: the overrides ``method: policy`` training runs start from (:func:`.runner.policy_base`; None ->
    ``base``); ``policy_helpers``: the runner's (train_policy, policy_run_dir, policy_overrides), needed by
    ``method: policy`` curves."""
    import time

    fig = cfg.figure
    chosen = defaultdict(list)  # panel label -> its curves of this run (figure.part: one (panel, curve))
    panels = {}
    for _, panel, curve in task_list:
        chosen[panel.label].append(curve)
        panels[panel.label] = panel
    s = settings(fig)
    seed0 = int(cfg.seed) + int(cfg.budget.eval_seed_offset)
    options = dict(fig.get("solver_options", {}) or {})
    ao_options = dict(options.get("ao", {}) or {})
    rows = []
    for label, curves in chosen.items():
        panel = panels[label]
        pcfg = compose(list(base) + list(panel.overrides))
        save_point_config(out, panel, curves[0], pcfg)
        sc0 = as_scenario_config(pcfg.scenario)
        ps = settings(pcfg.figure)  # a panel may set its own figure.wideband.* (e.g. distances)
        policy_dirs = {}  # curve label -> its trained run (one per policy curve, before the points)
        for curve in curves:
            if curve.method == POLICY:
                bar.set_postfix_str(f"{panel.label[:30]} | {curve.label[:28]} | training")
                if policy_helpers is None:
                    raise ValueError("figure.panels.curves.method: policy curves need the runner's policy helpers "
                                     "(run fig_wideband through python -m ris_thz.figures)")
                policy_dirs[curve.label] = train_wideband_policy(base if pbase is None else pbase, cfg, out, panel,
                                                                 curve, ps, compose, policy_helpers)
                bar.update(1)
        for j, (sweep, bw, n_i, d) in enumerate(points(ps)):
            sc = dataclasses.replace(sc0, bandwidth_hz=bw * 1e9, subcarriers=int(ps["subcarriers"]), distance_m=d,
                                     ris_elements=sc0.ris_elements if n_i is None else n_i,
                                     ris_rows=sc0.ris_rows if n_i is None else None)
            gen = make_generator(seed0 + 7919 * j)
            band, centre = sample_wideband(sc, int(fig.num_channels), generator=gen)
            power = tx_power_w(sc)
            t0 = time.perf_counter()
            centre_bf = solve("ao", centre, power=power, seed=seed0, **ao_options)
            centre_ms = (time.perf_counter() - t0) * 1e3
            for curve in curves:
                if curve.method == POLICY:
                    if sc.ris_elements != sc0.ris_elements:
                        continue  # the policy is built for the panel's N_i
                    from ..training import evaluate_policy

                    t0 = time.perf_counter()
                    rate = evaluate_policy(policy_dirs[curve.label], band, refine_steps=1, noise_sigma=0.0)[0]
                    ms = (time.perf_counter() - t0) * 1e3
                    res = {"rate": rate}
                    for b, r in enumerate(res["rate"].tolist()):
                        rows.append({"panel": panel.label, "curve": curve.label, "method": curve.method,
                                     "sweep": sweep, "bandwidth_ghz": bw, "ris_elements": sc.ris_elements,
                                     "distance_m": d, "channel": b, "sum_rate": r, "throughput_gbps": r * bw,
                                     "solve_time_ms": ms / len(res["rate"])})
                    continue
                if curve.method not in METHODS:
                    raise ValueError(f"figure.panels.curves.method: expected one of {sorted(METHODS) + [POLICY]} "
                                     f"for fig_wideband, got {curve.method!r}")
                t0 = time.perf_counter()
                opts = dict(options.get(curve.method, ao_options) or {})  # per_subcarrier may run a cheaper AO
                res = solve_wideband(band, centre, power=power, seed=seed0, centre_bf=centre_bf,
                                     ao_options=opts if curve.method == "per_subcarrier" else ao_options,
                                     wideband_iters=int(ps["wideband_iters"]),
                                     wmmse_iters=int(ps["wmmse_iters"]),
                                     **({"extra_starts": tuple(int(x) for x in ps["extra_starts"])}
                                        if curve.method == "wideband" else {}),
                                     **METHODS[curve.method])
                ms = (time.perf_counter() - t0) * 1e3 + (centre_ms if curve.method != "per_subcarrier" else 0.0)
                for b, rate in enumerate(res["rate"].tolist()):
                    rows.append({"panel": panel.label, "curve": curve.label, "method": curve.method, "sweep": sweep,
                                 "bandwidth_ghz": bw, "ris_elements": sc.ris_elements, "distance_m": d, "channel": b,
                                 "sum_rate": rate, "throughput_gbps": rate * bw,
                                 "solve_time_ms": ms / len(res["rate"])})
            bar.update(1)
    return rows


def train_wideband_policy(pbase: list[str], cfg, out: Path, panel, curve, ps: dict, compose,
                          policy_helpers: tuple) -> Path:
    """Train the (panel, curve) policy on the wideband reward (module doc) into ``out/policy/<panel>/<curve>``,
    composed from ``pbase`` (the figure's policy base overrides) + the panel's and curve's overrides +
    ``figure.policy`` + ``subcarriers`` / ``scenario.bandwidth_hz`` of the reference point
    (``train_policy`` = :func:`ris_thz.experiments.runner.train_policy`: mode heldout, its own single-action
    summary on the figure's channel count); returns the run dir."""
    train_policy, policy_run_dir, policy_overrides = policy_helpers  # from .runner (which imports this module)
    fig = cfg.figure
    run_dir = policy_run_dir(out, panel, curve)
    overrides = (list(pbase) + list(panel.overrides) + list(curve.overrides) + policy_overrides(fig, cfg.scale)
                 + [f"subcarriers={int(ps['subcarriers'])}",
                    f"scenario.bandwidth_hz={float(ps['ref_bandwidth_ghz']) * 1e9!r}"])
    tcfg = compose(overrides)
    train_policy(tcfg, run_dir, distance=float(ps["ref_distance"]), seed=int(tcfg.seed),
                 num_channels=int(fig.num_channels))
    return run_dir


# ---- summaries -------------------------------------------------------------------------------------------------
def _means(rows: list[dict]) -> dict:
    """(panel, curve, sweep, bandwidth, N_i, distance) -> mean throughput in Gbps over the channels."""
    acc = defaultdict(list)
    for r in rows:
        key = (r["panel"], r["curve"], r["sweep"], float(r["bandwidth_ghz"]), int(float(r["ris_elements"])),
               float(r["distance_m"]))
        acc[key].append(float(r["throughput_gbps"]))
    return {k: sum(v) / len(v) for k, v in acc.items()}


def summary(meta: dict, rows: list[dict]) -> dict:
    """panel -> curve -> {"bandwidth": [(bw, throughput at ref_distance, range m, range status)],
    "ris_elements": [(N_i, throughput)], "method": method}; ranges at ``figure.threshold_gbps``."""
    spec = meta["figure"]
    s = dict(DEFAULTS, **(spec.get("wideband") or {}))
    thr = float(spec.get("threshold_gbps", 1.0))
    means = _means(rows)
    method = {(r["panel"], r["curve"]): r["method"] for r in rows}
    out: dict = defaultdict(dict)
    for (panel, curve), m in method.items():
        bw_items = []
        for bw in sorted({k[3] for k in means if k[:3] == (panel, curve, "bandwidth")}):
            dist = sorted({k[5] for k in means if k[:4] == (panel, curve, "bandwidth", bw)})
            n_i = next(k[4] for k in means if k[:4] == (panel, curve, "bandwidth", bw))
            vals = [means[(panel, curve, "bandwidth", bw, n_i, d)] for d in dist]
            rng, status = coverage_range(dist, torch.tensor(vals), thr)
            ref = min(dist, key=lambda d: abs(d - float(s["ref_distance"])))
            bw_items.append((bw, means[(panel, curve, "bandwidth", bw, n_i, ref)], float(rng), int(status)))
        n_items = {k[4]: v for k, v in means.items() if k[:3] == (panel, curve, "ris_elements")}
        own = [(k[4], v) for k, v in means.items() if k[:3] == (panel, curve, "bandwidth")
               and abs(k[3] - float(s["ref_bandwidth_ghz"])) < 1e-9 and abs(k[5] - float(s["ref_distance"])) < 1e-9]
        if n_items and own:  # the panel's own N_i at the reference point, from the bandwidth sweep
            n_items.setdefault(own[0][0], own[0][1])
        n_items = sorted(n_items.items())
        out[panel][curve] = {"bandwidth": bw_items, "ris_elements": n_items, "method": m}
    return out


def _range_text(rng: float, status: int, dmax: float) -> str:
    if status == NEVER:
        return "never"
    if status == ABOVE:
        return f">= {dmax:g} m"
    return f"{rng:.0f} m"


def table_lines(meta: dict, rows: list[dict]) -> list[str]:
    """REPORT.md table: per panel and curve, throughput at ref_distance and the 1 Gbps range per bandwidth, and the
    throughput vs N_i at the reference bandwidth."""
    spec = meta["figure"]
    s = dict(DEFAULTS, **(spec.get("wideband") or {}))
    summ = summary(meta, rows)
    dmax = max(float(r["distance_m"]) for r in rows)
    bws = [float(b) for b in s["bandwidths_ghz"]]
    lines = ["", f"**Throughput at d = {float(s['ref_distance']):g} m (Gbps) / coverage range at "
                 f"{float(spec.get('threshold_gbps', 1.0)):g} Gbps** ({s['subcarriers']} subcarriers, "
                 f"{spec['num_channels']} channels, distances {sorted({float(r['distance_m']) for r in rows})} m, "
                 "linear interpolation; a panel may set its own)", "",
             "| panel | curve | " + " | ".join(f"{b:g} GHz" for b in bws) + " |",
             "|---|---|" + "---|" * len(bws)]
    for panel, curves in summ.items():
        for curve, item in curves.items():
            cells = {bw: f"{tp:.2f} / {_range_text(r, st, dmax)}" for bw, tp, r, st in item["bandwidth"]}
            lines.append(f"| {panel} | {curve} | " + " | ".join(cells.get(b, "") for b in bws) + " |")
    ns = sorted({int(n) for c in summ.values() for item in c.values() for n, _ in item["ris_elements"]})
    lines += ["", f"**Throughput vs N_i at {float(s['ref_bandwidth_ghz']):g} GHz, d = {float(s['ref_distance']):g} m "
                  "(Gbps)**", "", "| panel | curve | " + " | ".join(f"N_i={n}" for n in ns) + " |",
              "|---|---|" + "---|" * len(ns)]
    for panel, curves in summ.items():
        for curve, item in curves.items():
            cells = dict(item["ris_elements"])
            if not cells:  # this panel has no N_i sweep
                continue
            lines.append(f"| {panel} | {curve} | " + " | ".join(f"{cells[n]:.2f}" if n in cells else "" for n in ns)
                         + " |")
    return lines


def assess_wideband(meta: dict, rows: list[dict]) -> list[dict]:
    """One verdict per panel: does the narrowband design (AO at f_c, frequency-flat RIS) keep >= 95 % of the
    squint-free throughput (TTD, or the per-subcarrier bound) at the reference bandwidth and distance, and
    >= 95 % of its 1 Gbps range?"""
    spec = meta["figure"]
    s = dict(DEFAULTS, **(spec.get("wideband") or {}))
    ref_bw = float(s["ref_bandwidth_ghz"])
    dmax = max(float(r["distance_m"]) for r in rows)
    claims = []
    for panel, curves in summary(meta, rows).items():
        by_method = {item["method"]: (curve, item) for curve, item in curves.items()}
        if "center" not in by_method:
            continue
        ref_m = "ttd" if "ttd" in by_method else "per_subcarrier" if "per_subcarrier" in by_method else None
        if ref_m is None:
            continue
        def pick(m, panel_methods=by_method):
            return next((x for x in panel_methods[m][1]["bandwidth"] if abs(x[0] - ref_bw) < 1e-9), None)

        c, r = pick("center"), pick(ref_m)
        if c is None or r is None:
            continue
        tp_ratio = c[1] / r[1] if r[1] > 0 else math.nan
        both_cross = c[3] not in (NEVER, ABOVE) and r[3] not in (NEVER, ABOVE)
        rng_ratio = c[2] / r[2] if both_cross and r[2] > 0 else math.nan
        wb = pick("wideband") if "wideband" in by_method else None
        ours = (f"{panel}: narrowband design keeps {100 * tp_ratio:.1f} % of the {ref_m} throughput at "
                f"{ref_bw:g} GHz, d = {float(s['ref_distance']):g} m ({c[1]:.2f} vs {r[1]:.2f} Gbps"
                + (f"; wideband AO {wb[1]:.2f}" if wb else "") + "); 1 Gbps range "
                f"{_range_text(c[2], c[3], dmax)} vs {_range_text(r[2], r[3], dmax)}"
                + (f" ({100 * rng_ratio:.0f} %)" if not math.isnan(rng_ratio) else ""))
        ok = tp_ratio >= 0.95 and (math.isnan(rng_ratio) or rng_ratio >= 0.95)
        verdict = "holds" if ok else "does not hold"
        claims.append({"claim": f"the narrowband (flat) model at {ref_bw:g} GHz is accurate ({panel})",
                       "ours": ours, "verdict": verdict})
    return claims


def plot_wideband_figure(meta: dict, rows: list[dict], path: Path) -> Path:
    """One row per panel: throughput at ref_distance vs bandwidth, 1 Gbps range vs bandwidth, throughput vs N_i."""
    import matplotlib

    matplotlib.use("Agg")  # as plotting._plt (that module imports this one)
    import matplotlib.pyplot as plt

    spec = meta["figure"]
    s = dict(DEFAULTS, **(spec.get("wideband") or {}))
    summ = summary(meta, rows)
    panels = list(summ)
    fig, axes = plt.subplots(len(panels), 3, figsize=(14, 3.6 * len(panels)), squeeze=False)
    for i, panel in enumerate(panels):
        for curve, item in summ[panel].items():
            bw = [x[0] for x in item["bandwidth"]]
            axes[i][0].plot(bw, [x[1] for x in item["bandwidth"]], marker="o", label=curve)
            axes[i][1].plot(bw, [x[2] for x in item["bandwidth"]], marker="o", label=curve)
            if item["ris_elements"]:
                axes[i][2].plot([x[0] for x in item["ris_elements"]], [x[1] for x in item["ris_elements"]],
                                marker="o", label=curve)
        axes[i][0].set(xlabel="bandwidth (GHz)", ylabel=f"throughput at {float(s['ref_distance']):g} m (Gbps)",
                       title=panel)
        axes[i][1].set(xlabel="bandwidth (GHz)", ylabel=f"range at {float(spec.get('threshold_gbps', 1)):g} Gbps (m)",
                       yscale="log")
        axes[i][2].set(xlabel="N_i", ylabel=f"throughput at {float(s['ref_bandwidth_ghz']):g} GHz (Gbps)", xscale="log")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
        if not any(item["ris_elements"] for item in summ[panel].values()):  # this panel has no N_i sweep
            axes[i][2].set_axis_off()
            axes[i][2].text(0.5, 0.5, "no N_i sweep in this panel\n(figure.wideband.ris_elements)", ha="center",
                            va="center", transform=axes[i][2].transAxes, fontsize=9, color="0.4")
        axes[i][0].legend(fontsize=7)
    fig.suptitle(spec.get("title", "fig_wideband"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---- closing note: measured beam squint vs the closed form -----------------------------------------------------
def dirichlet(n: int, x: torch.Tensor) -> torch.Tensor:
    """sin(n x / 2) / (n sin(x / 2)): the normalised array factor of n equally spaced elements (1 at x = 0)."""
    small = x.abs() < 1e-12
    return torch.where(small, torch.ones_like(x), torch.sin(n * x / 2) / (n * torch.sin(x / 2).where(~small, x)))


def squint_gains(cfg) -> tuple[torch.Tensor, torch.Tensor]:
    """(measured [S], closed form [S]) array gain of a centre-designed RIS at every subcarrier over the coherent
    gain, single user at the cluster centre, pure LoS, I = 1 (``cfg``: a wideband ScenarioConfig with users = 1,
    antennas = 1). Closed form (planar far field, Dovelos et al. 2021): the UPA array factor of the phase error
    eps_n = 2 pi (f_s - f_c) / c (r_n - r_c) . (u_in - u_out),
    |AF|^2 = D_rows(k s z . (u_in - u_out))^2 D_cols(k s t . (u_in - u_out))^2, k = 2 pi (f_s - f_c) / c."""
    from ..channel import SPEED_OF_LIGHT, scenario_layout
    from ..channel.wideband import subcarrier_frequencies
    from ..system import cascaded_channel, tie_phases

    band, centre = sample_wideband(cfg, 1, generator=make_generator(0))
    c = centre.g[:, 0, :] * centre.H[0][:, :, 0]
    theta = [c.conj() / c.abs()]  # coherent at the carrier
    h = cascaded_channel(band.H, band.g, band.w, [tie_phases(theta[0], cfg.subcarriers)])[:, 0, 0]
    measured = (h.abs() / (band.g[:, 0, :] * band.H[0][:, :, 0]).abs().sum(-1)).square().double()
    lay = scenario_layout(cfg)
    u_in = (lay.ris_centres[0] - lay.bs_position) / (lay.ris_centres[0] - lay.bs_position).norm()
    u_out = (lay.user_centre - lay.ris_centres[0]) / (lay.user_centre - lay.ris_centres[0]).norm()
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    t = torch.linalg.cross(z, lay.ris_normals[0])
    t = t / t.norm()
    rows, cols = lay.ris_shapes[0]
    k = 2 * math.pi * (subcarrier_frequencies(cfg.frequency_hz, cfg.bandwidth_hz, cfg.subcarriers)
                       - cfg.frequency_hz) / SPEED_OF_LIGHT * lay.spacing_m
    closed = (dirichlet(rows, k * (z @ (u_in - u_out))) * dirichlet(cols, k * (t @ (u_in - u_out)))).square()
    return measured, closed


def squint_table(ris_elements=(4, 64, 128), bandwidths_ghz=(1.0, 3.0, 6.0, 12.0, 24.0), subcarriers: int = 16,
                 **scenario) -> list[dict]:
    """Band-mean and band-edge squint loss (dB) of a centre design, measured on the channel model (spherical
    wavefront) and the closed form, in the fig_wideband geometry (``ends``, RIS tilted 20 deg) by default."""
    from ..channel import ScenarioConfig

    base = dict(num_hops=1, users=1, antennas=1, rician_k_h=math.inf, rician_k_g=math.inf, rician_k_w=math.inf,
                blockage_probability=1.0, user_spread_m=0.0, placement="ends", ris_tilt_deg=20.0,
                subcarriers=subcarriers)
    base.update(scenario)
    out = []
    for n in ris_elements:
        for bw in bandwidths_ghz:
            m, c = squint_gains(ScenarioConfig(ris_elements=int(n), bandwidth_hz=bw * 1e9, **base))
            db = lambda x: -10 * math.log10(max(float(x), 1e-30))  # noqa: E731
            out.append({"ris_elements": int(n), "bandwidth_ghz": bw, "mean_loss_db": db(m.mean()),
                        "mean_loss_db_closed": db(c.mean()), "edge_loss_db": db(m[0]), "edge_loss_db_closed": db(c[0]),
                        "max_abs_err": float((m - c).abs().max())})
    return out


@torch.no_grad()
def single_action(run_dir, band, *, device="cpu", repeats: int = 5) -> tuple[torch.Tensor, float]:
    """(band rate [B] of the trained policy's single deterministic action on the wideband channels ``band``, ms per
    channel of that action): one forward pass from the channels plus the env's feasible projection (hardware, tied
    phases, the ``phases_precoder`` on every subcarrier row), timed over ``repeats`` runs after one warm-up; env
    set-up and checkpoint loading are not counted. ``run_dir``: a training run dir or checkpoint."""
    import time

    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..envs import unwrap
    from ..training.policy import load_policy

    actor, _, env, _ = load_policy(run_dir, band, steps=1, device=device)
    actor.eval()
    td = env.reset()
    base = unwrap(env)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        base.project(actor(td.clone()).get("action"))  # warm-up
        t0 = time.perf_counter()
        for _ in range(int(repeats)):
            base.project(actor(td.clone()).get("action"))
        ms = 1e3 * (time.perf_counter() - t0) / int(repeats) / env.batch_size[0]
        rate = env.step(actor(td))["next", "sum_rate"]
    return rate.double().cpu(), ms


def single_action_main(argv: list[str]) -> None:
    """``single-action RUN_DIR [subcarriers=S] [num_channels=32] [seed=1234]``: the trained policy's single action on
    the wideband held-out set that ``python -m ris_thz.evaluate`` draws for the run's scenario with
    ``subcarriers=S`` and ``seed`` (default 1234, the evaluate app's: the same channels): mean band rate and ms
    per channel."""
    from ..channel.config import ScenarioConfig
    from ..checkpoint import load_checkpoint
    from ..evaluation.wideband import wideband_heldout

    run_dir, opts = argv[0], dict(a.split("=", 1) for a in argv[1:])
    sc = dict(load_checkpoint(run_dir)["config"]["scenario"])
    known = {f.name for f in dataclasses.fields(ScenarioConfig)}
    scenario = as_scenario_config({k: v for k, v in sc.items() if k in known})
    scenario = dataclasses.replace(scenario, subcarriers=int(opts.get("subcarriers", scenario.subcarriers)))
    band, _ = wideband_heldout(scenario, int(opts.get("num_channels", 32)), int(opts.get("seed", 1234)), "cpu")
    rate, ms = single_action(run_dir, band)
    print(f"single action on {rate.numel()} channels, subcarriers={scenario.subcarriers}: band rate "
          f"{float(rate.mean()):.4f} bit/s/Hz ({float(rate.mean()) * scenario.bandwidth_hz / 1e9:.2f} Gbps), "
          f"{ms:.2f} ms per channel (forward pass + feasible projection and precoders)")


def main(argv=None) -> None:
    """``python -m ris_thz.experiments.wideband``: the squint table (measured vs closed form) as Markdown;
    ``... single-action RUN_DIR [subcarriers=S] [num_channels=N] [seed=s]``: :func:`single_action_main`."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    torch.set_num_threads(1)
    if argv and argv[0] == "single-action":
        return single_action_main(argv[1:])
    print("| N_i | bandwidth | band-mean loss measured | closed form | edge loss measured | closed form | "
          "max abs. error of the gain (of 1) |")
    print("|---|---|---|---|---|---|---|")
    for r in squint_table():
        print(f"| {r['ris_elements']} | {r['bandwidth_ghz']:g} GHz | {r['mean_loss_db']:.3f} dB | "
              f"{r['mean_loss_db_closed']:.3f} dB | {r['edge_loss_db']:.2f} dB | {r['edge_loss_db_closed']:.2f} dB | "
              f"{r['max_abs_err']:.1e} |")


if __name__ == "__main__":
    main()
