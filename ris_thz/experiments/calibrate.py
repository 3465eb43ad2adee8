"""Single-user LoS link budget and coverage range, and the one-time fit of ``scenario.extra_loss_db``.

The coverage claims of the paper are statements about where throughput curves cross 1 Gbps. For one user and
pure LoS (Rician K = inf, the user at the cluster centre) the best beamformer is known in closed form up to the
RIS phases: MRT at the BS with the RIS chain aligned to the user (:func:`ris_thz.beamforming.alignment.
user_alignment`, block ascent of the single-user gain; Wu & Zhang 2019 for one hop), so the received SNR is
``P_t ||h||^2 / sigma_n^2`` (the single-user optimum of eq. sys_6) and its 1 Gbps range follows by bisection on
the distance. Every number comes from the project's own channel sampler (:func:`ris_thz.channel.sample_channels`),
i.e. the same path-loss and element-gain functions as every figure.

``python -m ris_thz.experiments.calibrate`` prints

* the link-budget table (no RIS / 1 hop / 2 hops and N_i 64 -> 128, per scenario reading);
* the fit of ``extra_loss_db`` for ``scenario=paper_calibrated``: the receiver-side loss L (dB) that puts the
  paper's 1 Gbps crossings inside its 1-20 m axis. The paper gives no crossing distances, only the ratios
  (two hops ~ +50 % over no RIS, ~ +14 % over one hop) and the axis; the targets are therefore
  ``t_2 = anchor`` (default 20 m, the axis end), ``t_1 = anchor / 1.14``, ``t_0 = anchor / 1.5``, and L minimises
  ``sum_i (log10 d_i(L) - log10 t_i)^2`` over the three curves of ``scenario=paper_ends`` (N_i = 128, M = 8,
  P_t = 10 W) subject to every crossing <= 20 m (the constraint binds: the unconstrained optimum puts two hops
  at ~23 m). The residuals (log10 and %) are printed; ``--write`` stores L in ``conf/scenario/paper_calibrated.yaml``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from pathlib import Path

import torch

from ..channel import ScenarioConfig, sample_channels, scenario_noise_power_w
from ..channel.config import as_scenario_config

PAPER_RATIOS = {"2-hop / no-RIS": 1.50, "2-hop / 1-hop": 1.14, "N_i 64 -> 128": 1.38}  # the paper's claims
DEFAULT_ANCHOR_M = 20.0


def snr_threshold_db(rate_bps: float = 1e9, bandwidth_hz: float = 12e9) -> float:
    r"""Single-stream SNR in dB for ``rate_bps`` over ``bandwidth_hz``: :math:`10\log_{10}(2^{R/B} - 1)`
    (Shannon, eq. sys_6 for one user; 1 Gbps over 12 GHz: -12.26 dB)."""
    return 10.0 * math.log10(2.0 ** (rate_bps / bandwidth_hz) - 1.0)


def single_user_los(cfg, **changes) -> ScenarioConfig:
    """``cfg`` reduced to one user at the cluster centre, pure LoS on every link (K = inf), complex128."""
    cfg = as_scenario_config(cfg)
    return dataclasses.replace(cfg, users=1, user_spread_m=0.0, rician_k_h=math.inf, rician_k_g=math.inf,
                               rician_k_w=math.inf, small_scale="rician", blockage_probability=0.0,
                               dtype="complex128", **changes)


def single_user_snr_db(cfg, distance_m: float, rounds: int = 8) -> float:
    r"""Best received SNR in dB of the single-user LoS version of ``cfg`` at BS-user distance ``distance_m`` (m).

    :math:`\mathrm{SNR} = P_t \|\mathbf{h}\|^2 / \sigma_n^2` with :math:`\mathbf{h}^T = \mathbf{g}^T \Phi_I
    \mathbf{H}_I \cdots \Phi_1 \mathbf{H}_1 + \mathbf{w}^T` (eq. sys_1) and MRT (the single-user optimum of the
    precoder); the phases from ``rounds`` rounds of single-user alignment from theta = 1 (I = 0: the direct link).
    """
    from ..beamforming.alignment import user_alignment

    sc = single_user_los(cfg, distance_m=float(distance_m))
    ch = sample_channels(sc, 1, generator=torch.Generator().manual_seed(0))
    scale = math.sqrt(float(sc.tx_power_w) / scenario_noise_power_w(sc))  # channels in units of sqrt(P / sigma^2)
    w = ch.w * scale
    if sc.num_hops == 0:
        gain = float(w.abs().square().sum())
    else:
        _, g = user_alignment(ch.H, ch.g * scale, w, rounds)
        gain = float(g.reshape(-1)[0])
    return 10.0 * math.log10(max(gain, 1e-300))


def coverage_distance(cfg, threshold_db: float | None = None, lo: float = 0.3, hi: float = 5000.0,
                      grid: int = 48, iters: int = 40) -> float:
    """Largest distance (m) in [lo, hi] at which :func:`single_user_snr_db` is still >= ``threshold_db``
    (default 1 Gbps over the scenario's bandwidth): a log grid finds the last sample above, bisection refines it.
    Returns ``lo`` if even ``lo`` is below, ``hi`` if still above at ``hi`` (censored)."""
    sc = as_scenario_config(cfg)
    thr = snr_threshold_db(1e9, sc.bandwidth_hz) if threshold_db is None else float(threshold_db)
    ds = torch.logspace(math.log10(lo), math.log10(hi), grid, dtype=torch.float64).tolist()
    above = [single_user_snr_db(sc, d) >= thr for d in ds]
    if not any(above):
        return lo
    last = max(i for i, a in enumerate(above) if a)
    if last == len(ds) - 1:
        return hi
    a, b = ds[last], ds[last + 1]
    for _ in range(iters):
        mid = math.sqrt(a * b)
        if single_user_snr_db(sc, mid) >= thr:
            a = mid
        else:
            b = mid
    return math.sqrt(a * b)


def preset(name: str, **changes) -> ScenarioConfig:
    """``conf/scenario/<name>.yaml`` composed with the figures' defaults (M = 8, N_i = 128, P_t = 10 W)."""
    from .runner import compose

    cfg = compose([f"scenario={name}", "ris_elements=128", "antennas=8", "tx_power_w=10"])
    return as_scenario_config(cfg.scenario, **changes)


def ranges(cfg, threshold_db: float | None = None) -> dict[str, float]:
    """1 Gbps single-user LoS ranges (m) of ``cfg`` with 0, 1 and 2 RIS hops and with N_i = 64 at 2 hops."""
    sc = as_scenario_config(cfg)
    out = {f"{i} hops": coverage_distance(dataclasses.replace(sc, num_hops=i), threshold_db) for i in (0, 1, 2)}
    out["2 hops, N_i=64"] = coverage_distance(dataclasses.replace(sc, num_hops=2, ris_elements=64), threshold_db)
    return out


def link_budget_rows(extra_loss_db: float | None = None) -> list[dict]:
    """The rows of the link-budget table with the project's functions: literal ``paper``, ``paper_aperture``,
    ``paper_ends`` (RISs ``ends_offset_m`` from BS and users, aperture, direct unblocked) and ``paper_ends`` +
    ``extra_loss_db`` (default: ``paper_calibrated``'s value)."""
    cal = preset("paper_calibrated")
    loss = cal.extra_loss_db if extra_loss_db is None else float(extra_loss_db)
    readings = [("literal `paper`", preset("paper")),
                ("`paper_aperture` (chain, direct -40 dB)", preset("paper_aperture")),
                ("`paper_ends` (RISs 1 m from BS and users, aperture, direct unblocked)", preset("paper_ends")),
                (f"`paper_calibrated` (paper_ends + {loss:.1f} dB extra loss)", preset("paper_ends", extra_loss_db=loss))]
    rows = []
    for label, sc in readings:
        r = ranges(sc)
        rows.append({"reading": label, **r, "2-hop / no-RIS": r["2 hops"] / r["0 hops"],
                     "2-hop / 1-hop": r["2 hops"] / r["1 hops"], "N_i 64 -> 128": r["2 hops"] / r["2 hops, N_i=64"]})
    return rows


# ---- the fit ------------------------------------------------------------------------------------------
def targets(anchor_m: float = DEFAULT_ANCHOR_M) -> dict[int, float]:
    """The paper-implied 1 Gbps crossings (m) per hop count: 2 hops at ``anchor_m``, 1 hop at anchor / 1.14,
    no RIS at anchor / 1.5."""
    return {2: anchor_m, 1: anchor_m / PAPER_RATIOS["2-hop / 1-hop"], 0: anchor_m / PAPER_RATIOS["2-hop / no-RIS"]}


def snr_curves(cfg, lo: float = 0.3, hi: float = 300.0, grid: int = 160) -> tuple[list[float], dict[int, list[float]]]:
    """Single-user LoS SNR (dB) of ``cfg`` at 0, 1, 2 hops on a log grid of distances (m)."""
    sc = as_scenario_config(cfg)
    ds = torch.logspace(math.log10(lo), math.log10(hi), grid, dtype=torch.float64).tolist()
    return ds, {i: [single_user_snr_db(dataclasses.replace(sc, num_hops=i), d) for d in ds] for i in (0, 1, 2)}


def _crossing(ds: list[float], snr: list[float], thr: float) -> float:
    """Largest grid distance with snr >= thr, log-linearly interpolated to the next sample."""
    above = [i for i, s in enumerate(snr) if s >= thr]
    if not above:
        return ds[0]
    i = above[-1]
    if i == len(ds) - 1:
        return ds[-1]
    f = (snr[i] - thr) / (snr[i] - snr[i + 1])
    return math.exp(math.log(ds[i]) + f * (math.log(ds[i + 1]) - math.log(ds[i])))


def fit_extra_loss(cfg=None, anchor_m: float = DEFAULT_ANCHOR_M, axis_max_m: float = 20.0) -> dict:
    """Least-squares fit (log10 distance) of the receiver-side loss L (dB) to :func:`targets`, subject to every
    crossing lying on the paper's axis (<= ``axis_max_m``; without the constraint the two-hop crossing lands
    beyond 20 m because no RIS reaches less far relative to two hops than the paper's ratio says).

    L adds to the SNR threshold of every curve alike (:func:`ris_thz.channel.pathloss.receiver_loss`), so the
    curves are computed once at L = 0 and the crossing at threshold + L is read off them; a golden-section search
    over L in [0, 80] dB minimises the objective; the crossings at the optimum are then re-computed exactly
    (:func:`coverage_distance` with ``extra_loss_db = L``).

    Returns:
        dict with ``extra_loss_db``, ``anchor_m``, and per hop count ``targets``, ``crossings`` (m),
        ``residual_log10`` and ``residual_pct`` (crossing / target - 1).
    """
    sc = as_scenario_config(preset("paper_ends") if cfg is None else cfg, extra_loss_db=0.0)
    thr = snr_threshold_db(1e9, sc.bandwidth_hz)
    tg = targets(anchor_m)
    ds, snr = snr_curves(sc)

    def objective(loss: float) -> float:
        return sum((math.log10(_crossing(ds, snr[i], thr + loss)) - math.log10(tg[i])) ** 2 for i in tg)

    # constraint: every crossing inside the axis (<= axis_max_m); the smallest such L is the lower end of the search
    a, b = 0.0, 80.0
    for _ in range(60):
        mid = 0.5 * (a + b)
        if max(_crossing(ds, snr[i], thr + mid) for i in tg) > axis_max_m:
            a = mid
        else:
            b = mid
    a, b = b, 80.0
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        c, d = b - phi * (b - a), a + phi * (b - a)
        if objective(c) <= objective(d):
            b = d
        else:
            a = c
    loss = math.ceil(50.0 * (a + b)) / 100.0  # rounded up to 0.01 dB: keeps the constraint
    cross = {i: coverage_distance(dataclasses.replace(sc, num_hops=i, extra_loss_db=loss), thr) for i in tg}
    return {"extra_loss_db": loss, "anchor_m": anchor_m, "targets": tg, "crossings": cross,
            "residual_log10": {i: math.log10(cross[i] / tg[i]) for i in tg},
            "residual_pct": {i: 100.0 * (cross[i] / tg[i] - 1.0) for i in tg},
            "rms_log10": math.sqrt(sum(math.log10(cross[i] / tg[i]) ** 2 for i in tg) / len(tg))}


def calibration_check(extra_loss_db: float | None = None, anchor_m: float = DEFAULT_ANCHOR_M) -> dict:
    """Residuals of a given L (default: ``paper_calibrated``'s stored value) against :func:`targets`, computed
    exactly (three bisections, a few seconds): what REPORT.md prints."""
    cal = preset("paper_calibrated")
    loss = cal.extra_loss_db if extra_loss_db is None else float(extra_loss_db)
    tg = targets(anchor_m)
    cross = {i: coverage_distance(dataclasses.replace(cal, num_hops=i, extra_loss_db=loss)) for i in tg}
    return {"extra_loss_db": loss, "anchor_m": anchor_m, "targets": tg, "crossings": cross,
            "residual_log10": {i: math.log10(cross[i] / tg[i]) for i in tg},
            "residual_pct": {i: 100.0 * (cross[i] / tg[i] - 1.0) for i in tg}}


def residual_lines(fit: dict) -> list[str]:
    """Markdown table of a fit / check: hop count, target, crossing, residual."""
    lines = ["| curve (single user, LoS, N_i=128) | target [m] | crossing [m] | residual |", "|---|---|---|---|"]
    names = {0: "no RIS (MRT)", 1: "1 hop", 2: "2 hops"}
    for i in sorted(fit["targets"]):
        lines.append(f"| {names[i]} | {fit['targets'][i]:.2f} | {fit['crossings'][i]:.2f} | "
                     f"{fit['residual_pct'][i]:+.1f} % ({fit['residual_log10'][i]:+.3f} log10) |")
    return lines


def table_lines(rows: list[dict]) -> list[str]:
    """Markdown form of :func:`link_budget_rows`."""
    lines = ["| reading | no RIS | 1 hop | 2 hops | 2-hop / no-RIS (paper ~1.50) | 2-hop / 1-hop (~1.14) | "
             "N_i 64->128 at 2 hops (~1.38) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['reading']} | {r['0 hops']:.1f} m | {r['1 hops']:.1f} | {r['2 hops']:.1f} | "
                     f"{r['2-hop / no-RIS']:.2f} | {r['2-hop / 1-hop']:.2f} | {r['N_i 64 -> 128']:.2f} |")
    return lines


def write_preset_value(loss_db: float, path: Path | None = None) -> Path:
    """Store the fitted L as ``extra_loss_db:`` in ``conf/scenario/paper_calibrated.yaml`` (the line is replaced)."""
    from ..config import CONF_DIR

    path = Path(CONF_DIR) / "scenario" / "paper_calibrated.yaml" if path is None else Path(path)
    text = path.read_text()
    new, n = re.subn(r"(?m)^extra_loss_db:.*$", f"extra_loss_db: {loss_db:.2f}   # fitted by "
                     f"`python -m ris_thz.experiments.calibrate --write` (see the header)", text)
    if n != 1:
        raise ValueError(f"{path}: expected one `extra_loss_db:` line, found {n}")
    path.write_text(new)
    return path


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--anchor", type=float, default=DEFAULT_ANCHOR_M,
                        help="target 1 Gbps crossing of the two-hop curve [m] (default: 20, the paper's axis end)")
    parser.add_argument("--write", action="store_true", help="store the fitted value in paper_calibrated.yaml")
    parser.add_argument("--no-table", action="store_true", help="skip the link-budget table")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    fit = fit_extra_loss(anchor_m=args.anchor)
    print(f"fitted extra_loss_db = {fit['extra_loss_db']:.2f} dB (anchor: two hops at {args.anchor:g} m; "
          f"rms residual {fit['rms_log10']:.3f} log10)")
    print("\n".join(residual_lines(fit)))
    if args.write:
        print(f"wrote {write_preset_value(fit['extra_loss_db'])}")
    if not args.no_table:
        print()
        print("\n".join(table_lines(link_budget_rows(fit["extra_loss_db"]))))
    return fit


if __name__ == "__main__":
    main()
