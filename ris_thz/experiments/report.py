"""REPORT.md: per figure the settings, modelling assumptions, the paper's claims, our numbers and a verdict.

Everything is computed from the figure dirs' CSV + ``figure.json`` (as the plots are). Verdict vocabulary:

* **holds** -- same direction and a magnitude within a factor 2 of the paper's number (or the stated ordering
  holds everywhere);
* **partly** -- same direction, magnitude off by more than 2x (and a bootstrap CI excluding zero), or the ordering
  holds in most but not all cases;
* **does not hold** -- opposite direction / ordering violated in most cases;
* **not testable** -- the curves never cross the threshold inside the sampled distances (coverage censored),
  so the range claim cannot be measured in this setting (the reason is printed).
"""

from __future__ import annotations

import functools

import math
import re
from collections.abc import Callable
from pathlib import Path

import torch

from .coverage import ABOVE, NEVER, coverage_range, estimate_ranges, range_gain
from .plotting import distance_summary, per_channel_matrix, steps_series
from .runner import family, label_values, load_figure, setting, slug

HOLDS, PARTLY, FAILS, UNTESTABLE = "holds", "partly", "does not hold", "not testable"


def _claim(claim: str, ours: str, verdict: str) -> dict:
    return {"claim": claim, "ours": ours, "verdict": verdict}


def magnitude_verdict(measured: float, claimed: float) -> str:
    """holds within a factor 2 of the claim (same sign), partly with the same sign, else does not hold."""
    if not math.isfinite(measured):
        return UNTESTABLE
    if measured <= 0 < claimed:
        return FAILS
    ratio = measured / claimed
    return HOLDS if 0.5 <= ratio <= 2.0 else PARTLY


def ordering_verdict(ok: int, total: int) -> str:
    if total == 0:
        return UNTESTABLE
    if ok == total:
        return HOLDS
    return PARTLY if ok > total / 2 else FAILS


def find_curve(curves, *needles: str) -> str | None:
    for c in curves:
        if all(n.lower() in c.lower() for n in needles):
            return c
    return None


# ---- coverage tables ---------------------------------------------------------------------------------
def coverage_rows(meta: dict, rows: list[dict]) -> list[dict]:
    """Per panel x curve: coverage range at the threshold with bootstrap CI (each curve on its own grid)."""
    spec = meta["figure"]
    thr = float(spec.get("threshold_gbps", 1.0))
    out = []
    for panel, curves in distance_summary(rows).items():
        for curve in curves:
            dists, x = per_channel_matrix(rows, panel, curve)
            est = estimate_ranges(dists, x.unsqueeze(0), thr,
                                  int(spec.get("bootstrap", 1000)), seed=0)[0]
            out.append({"panel": panel, "curve": curve, "estimate": est, "d_min": dists[0], "d_max": dists[-1],
                        "text": est.describe(dists[0], dists[-1])})
    return out


def gain(meta: dict, rows: list[dict], panel: str, a: str, b: str) -> dict:
    """Range gain of curve a over b at the threshold, on the distances both were evaluated at (paired)."""
    spec = meta["figure"]
    da, xa = per_channel_matrix(rows, panel, a)
    db, xb = per_channel_matrix(rows, panel, b)
    common = [d for d in da if d in db]
    xa = xa[:, [da.index(d) for d in common]]
    xb = xb[:, [db.index(d) for d in common]]
    n = min(xa.shape[0], xb.shape[0])
    return range_gain(common, xa[:n], xb[:n], float(spec.get("threshold_gbps", 1.0)),
                      int(spec.get("bootstrap", 1000)), seed=0)


def gain_verdict(meta, rows, panel, a, b, claimed: float) -> tuple[str, str]:
    """(``describe`` of the range gain of a over b, verdict against the claimed gain)."""
    g = gain(meta, rows, panel, a, b)
    verdict = UNTESTABLE if g["kind"] == "undefined" else magnitude_verdict(g["gain"], claimed)
    if verdict == PARTLY and g["ci_low"] <= 0.0:
        verdict = FAILS  # the bootstrap CI includes no gain at all
    if g["kind"] == "lower_bound" and verdict == PARTLY and g["gain"] < claimed:
        verdict = UNTESTABLE  # a lower bound below the claim says nothing
    return g["describe"], verdict


def _gain_claim(meta, rows, panel, a, b, claimed: float, text: str) -> dict:
    if a is None or b is None:
        return _claim(text, "curves missing", UNTESTABLE)
    describe, verdict = gain_verdict(meta, rows, panel, a, b, claimed)
    return _claim(text, f"{a} vs {b}: {describe}", verdict)


# ---- curve families: DRL curves and their AO reference curves (same overrides, same channels) ----------
# A physics claim is judged on each family separately: the AO reference says what the system model allows,
# the DRL curve what the (short, at quick scale) DRL run found. Labels read "<family>, key=value, ...".
FAMILIES = ("AO", "DRL")


def pick(curves, fam: str, **values) -> str | None:
    """The first curve of family ``fam`` whose label has exactly these key=value tokens."""
    for c in curves:
        kv = label_values(c)
        if family(c) == fam and all(kv.get(k) == str(v) for k, v in values.items()):
            return c
    return None


def families(curves) -> list[str]:
    return [f for f in FAMILIES if any(family(c) == f for c in curves)]


def uses_policy(meta: dict) -> bool:
    """Whether the figure's DRL curves are trained held-out policies (``method: policy``)."""
    curves = [c for p in meta.get("figure", {}).get("panels", []) for c in p.get("curves", [])]
    return bool(meta.get("policy")) and any(c.get("method") == "policy" for c in curves)


def policy_where(policy: dict) -> str:
    """``over 1-20 m`` (trained over a distance range) or ``at 10 m`` (one training distance)."""
    d_range = policy.get("distance_range_m")
    return f"over {d_range[0]:g}-{d_range[1]:g} m" if d_range else f"at {policy['distance_m']:g} m"


def policy_budget(policy: dict) -> str:
    """``held-out policy, 25 updates x 32 ch over 1-20 m``: how the figure's policies were trained."""
    updates = int(policy["episodes"]) * int(policy["episode_steps"])
    return f"held-out policy, {updates} updates x {policy['num_envs']} ch {policy_where(policy)}"


def drl_budget(meta: dict) -> str:
    """``40 steps`` (or ``3x40 steps``): how long each DRL run trained; for policy curves
    :func:`policy_budget`."""
    if uses_policy(meta):
        return policy_budget(meta["policy"])
    b = meta.get("budget", {})
    steps, episodes = b.get("episode_steps", "?"), b.get("episodes", 1)
    return f"{steps} steps" if episodes == 1 else f"{episodes}x{steps} steps"


def policy_line(meta: dict) -> str:
    """The report's description of the ``method: policy`` curves: learner, budget, training distance(s), and
    which plotted distances are out of distribution for the policy (outside its training range)."""
    pol, spec = meta["policy"], meta["figure"]
    net = pol["network"]
    arch = (f"network `{net.get('name', net.get('kind'))}` (kind {net.get('kind')}"
            + (f", width {net['hidden']}" if "hidden" in net else "") + ")")
    d_range = pol.get("distance_range_m")
    if d_range:
        others = [d for d in spec["distances"] if not d_range[0] <= float(d) <= d_range[1]]
        where = (f"**over d in [{d_range[0]:g}, {d_range[1]:g}] m** (every update's channels spread over the range, "
                 f"`distance_range`)")
        grid = ""
    else:
        others = [d for d in spec["distances"] if float(d) != float(pol["distance_m"])]
        where = f"**at d = {pol['distance_m']:g} m only**"
        grid = ("" if pol["in_grid"] else
                f" (the training distance is not one of the plotted distances, so every plotted point is out of "
                f"distribution)")
    return (f"- DRL curves: ONE held-out policy per (panel, curve), `agent={pol['agent']}` ({pol['algorithm']}), "
            f"{arch}, action mode `{pol['action_mode']}` (precoder `{pol['phases_precoder']}`), trained "
            f"(`ris_thz.training.run`, mode `heldout`: fresh channels at every update, seed {pol['seed']}) for "
            f"{pol['episodes']} x {pol['episode_steps']} updates on {pol['num_envs']} channels each "
            f"{where}{grid}; the curve is that checkpoint's single deterministic action "
            f"(`evaluate_policy`, 1 step, no noise) on the same seeded channels as the classical curves at every "
            f"distance, {spec['num_channels']} channels per distance."
            + (f" **At d = {', '.join(f'{d:g}' for d in others)} m the channels are out of distribution for the "
               f"policy** (another path loss than it was trained on)." if others else ""))


def family_claim(meta: dict, text: str, judged: dict[str, tuple[str, str]]) -> dict:
    """One claim row from per-family ``(ours, verdict)``: "AO reference: ...; DRL (40 steps): ..." and
    "holds (AO) / does not hold (DRL, 40 steps)"."""
    if not judged:
        return _claim(text, "curves missing", UNTESTABLE)
    name = {"AO": "AO reference", "DRL": f"DRL ({drl_budget(meta)})"}
    tag = {"AO": "AO", "DRL": f"DRL, {drl_budget(meta)}"}
    ours = "; ".join(f"{name.get(f, f)}: {o}" for f, (o, _) in judged.items())
    verdict = " / ".join(f"{v} ({tag.get(f, f)})" for f, (_, v) in judged.items())
    return _claim(text, ours, verdict)


def curve_means(curves: dict) -> tuple[dict[str, float], list[float]]:
    """Mean throughput of every curve over the distances *all* curves of the panel share (DRL may run at fewer
    distances than its AO reference), so that the means are comparable across families; and those distances."""
    common = sorted(set.intersection(*({s["distance_m"] for s in items} for items in curves.values())))
    means = {c: sum(s["mean_throughput_gbps"] for s in items if s["distance_m"] in common) / len(common)
             for c, items in curves.items()}
    return means, common


def ordering_text(pairs, means, dists) -> tuple[str, str]:
    """(text, verdict) of "a > b for every pair" on mean-over-d throughputs."""
    ok = sum(means[a] > means[b] for a, b in pairs)
    text = "; ".join(f"{setting(a)}: {means[a]:.3g} vs {setting(b)}: {means[b]:.3g}" for a, b in pairs)
    over = ", ".join(f"{d:g}" for d in dists)
    return f"{text} Gbps (mean over d = {over} m; {ok}/{len(pairs)} as claimed)", ordering_verdict(ok, len(pairs))


def _mean_over_common(summary_panel: dict, a: str, b: str) -> tuple[list[float], torch.Tensor, torch.Tensor]:
    sa = {s["distance_m"]: s["mean_throughput_gbps"] for s in summary_panel[a]}
    sb = {s["distance_m"]: s["mean_throughput_gbps"] for s in summary_panel[b]}
    common = sorted(set(sa) & set(sb))
    return common, torch.tensor([sa[d] for d in common]), torch.tensor([sb[d] for d in common])


# ---- per figure ---------------------------------------------------------------------------------------
def assess_comparison(meta: dict, rows: list[dict]) -> list[dict]:
    out = []
    summary = distance_summary(rows)
    for panel, curves in summary.items():
        base = find_curve(curves, "without RIS")
        two = find_curve(curves, "DRL", "two hops")
        one = find_curve(curves, "DRL", "single hop")
        ao1 = find_curve(curves, "AO", "single hop")
        out.append(_gain_claim(meta, rows, panel, two, base, 0.50,
                               f"[{panel}] two-hop DRL ~ +50 % coverage range vs ZF without RIS at 1 Gbps"))
        out.append(_gain_claim(meta, rows, panel, two, one, 0.14,
                               f"[{panel}] two-hop DRL ~ +14 % coverage range vs single hop at 1 Gbps"))
        if two and base:
            d, t2, tb = _mean_over_common(curves, two, base)
            gap = t2 - tb
            ratio = (t2 / tb.clamp_min(1e-12))
            # the gap must grow in absolute terms (Gbps) *and* relative terms (ratio) to count as "holds"
            grows_abs = bool(gap[-1] > gap[0]) and bool((gap[1:] > gap[:-1]).all())
            grows_rel = bool(ratio[-1] > ratio[0]) and bool((ratio[1:] > ratio[:-1]).all())
            verdict = HOLDS if grows_abs and grows_rel else (PARTLY if grows_abs or grows_rel else FAILS)
            if float(ratio[-1]) < 1.05:
                verdict = FAILS  # at the largest distance two-hop DRL is not (>= 5 %) ahead: no gap to speak of
            out.append(_claim(f"[{panel}] the gap (two-hop DRL minus no-RIS baseline) grows with distance",
                              "gap [Gbps] at d=" + ", ".join(f"{x:g}" for x in d) + ": "
                              + ", ".join(f"{g:+.3g}" for g in gap.tolist())
                              + "; ratio " + ", ".join(f"{r:.3g}" for r in ratio.tolist()), verdict))
        if ao1 and one:
            d, ta, td = _mean_over_common(curves, ao1, one)
            r = float((ta / td.clamp_min(1e-12)).mean())
            verdict = HOLDS if 1.0 <= r <= 1.2 else (PARTLY if r > 1.2 else FAILS)
            out.append(_claim(f"[{panel}] AO single hop is a little better than DRL single hop",
                              f"mean AO/DRL throughput ratio {r:.3f} over d={d}", verdict))
        if two:
            others = [c for c in curves if c != two and "reference" not in c]
            wins = total = 0
            for c in others:
                d, t2, tc = _mean_over_common(curves, two, c)
                wins += int((t2 >= tc).sum())
                total += len(d)
            out.append(_claim(f"[{panel}] two-hop DRL nearly always gives the best throughput",
                              f"best (>= each benchmark) in {wins}/{total} (benchmark, distance) pairs",
                              ordering_verdict(wins, total)))
    return out


def _label_value(label: str, key: str) -> str | None:
    return label_values(label).get(key)


def assess_settings(meta: dict, rows: list[dict]) -> list[dict]:
    """Range gain N_i 64 -> 128 and the throughput ordering, each on the AO reference and on the DRL curves."""
    out = []
    for panel, curves in distance_summary(rows).items():
        fams = families(curves)
        for k in ("4", "32"):
            judged = {}
            for f in fams:
                a, b = pick(curves, f, N_i=128, K=k), pick(curves, f, N_i=64, K=k)
                if a and b:
                    judged[f] = gain_verdict(meta, rows, panel, a, b, 0.38)
            out.append(family_claim(meta, f"[{panel}] N_i 64 -> 128 gives ~ +38 % transmission distance (K={k})",
                                    judged))
        means, dists = curve_means(curves)
        judged = {}
        for f in fams:
            pairs = [(pick(curves, f, N_i=128, K=k), pick(curves, f, N_i=64, K=k)) for k in ("4", "32")]
            pairs += [(pick(curves, f, N_i=n, K=32), pick(curves, f, N_i=n, K=4)) for n in ("64", "128")]
            pairs = [(a, b) for a, b in pairs if a and b]
            if pairs:
                judged[f] = ordering_text(pairs, means, dists)
        out.append(family_claim(meta, f"[{panel}] larger RISs and more users give higher total throughput", judged))
    return out


def convergence_step(steps: list[int], avg: torch.Tensor, tol: float = 0.05) -> int:
    """First step after which the running-average reward stays within ``tol`` of its final value."""
    final = float(avg[-1])
    outside = ((avg - final).abs() > tol * abs(final)).nonzero()
    return steps[int(outside[-1]) + 1] if outside.numel() and int(outside[-1]) + 1 < len(steps) else (
        steps[0] if not outside.numel() else steps[-1])


def assess_power(meta: dict, rows: list[dict]) -> list[dict]:
    out = []
    for panel, curves in steps_series(rows, "average_reward").items():
        order = sorted(curves, key=lambda c: float(_label_value(c, "P_t") or 0))
        finals = {c: float(curves[c][1].mean(0)[-1]) for c in order}
        ok = sum(finals[a] < finals[b] for a, b in zip(order, order[1:]))
        out.append(_claim(f"[{panel}] instant and average rewards increase with P_t",
                          ", ".join(f"{c}: {finals[c]:.3f}" for c in order) + " bit/s/Hz (final average reward)",
                          ordering_verdict(ok, len(order) - 1)))
        conv = {c: convergence_step(curves[c][0], curves[c][1].mean(0)) for c in order}
        lo, hi = order[0], order[-1]
        verdict = HOLDS if conv[lo] < conv[hi] else FAILS
        out.append(_claim(f"[{panel}] converges faster at low power ({lo}) than at high power ({hi})",
                          ", ".join(f"{c}: step {conv[c]}" for c in order)
                          + " (running average within 5 % of its final value from then on)", verdict))
    return out


def assess_cdf(meta: dict, rows: list[dict]) -> list[dict]:
    out = []
    for panel, curves in steps_series(rows, "average_reward").items():
        med = {c: float(v.reshape(-1).median()) for c, (_, v) in curves.items()}
        p_pairs, n_pairs = [], []
        for c in curves:
            n, k, p = (_label_value(c, "N_i"), _label_value(c, "K"), _label_value(c, "P_t"))
            hi_p = find_curve(curves, f"N_i={n},", f"K={k},", "P_t=30")
            if p == "5" and hi_p:
                p_pairs.append((hi_p, c))
            hi_n = find_curve(curves, "N_i=64,", f"K={k},", f"P_t={p} ")
            if n == "32" and hi_n:
                n_pairs.append((hi_n, c))
        ok_p = sum(med[a] > med[b] for a, b in p_pairs)
        ok_n = sum(med[a] > med[b] for a, b in n_pairs)
        out.append(_claim(f"[{panel}] average rewards are larger with higher transmit power",
                          f"median higher at 30 W in {ok_p}/{len(p_pairs)} (N_i, K) pairs; medians: "
                          + ", ".join(f"{c}: {m:.3g}" for c, m in med.items()), ordering_verdict(ok_p, len(p_pairs))))
        out.append(_claim(f"[{panel}] average rewards are larger with more RIS elements (N_i 32 -> 64)",
                          f"median higher at N_i=64 in {ok_n}/{len(n_pairs)} (K, P_t) pairs",
                          ordering_verdict(ok_n, len(n_pairs))))
    return out


def assess_rician(meta: dict, rows: list[dict]) -> list[dict]:
    """K-factor 1 -> 10 ordering and the highest curve, each on the AO reference and on the DRL curves."""
    out = []
    for panel, curves in distance_summary(rows).items():
        fams = families(curves)
        means, dists = curve_means(curves)
        over = ", ".join(f"{d:g}" for d in dists)
        judged, highest = {}, {}
        for f in fams:
            pairs = [(pick(curves, f, I=i, K_H=10), pick(curves, f, I=i, K_H=1)) for i in ("1", "2")]
            pairs = [(a, b) for a, b in pairs if a and b]
            if pairs:
                judged[f] = ordering_text(pairs, means, dists)
            own = [c for c in curves if family(c) == f]
            best = max(own, key=means.get)
            want = pick(curves, f, I=2, K_H=10)
            highest[f] = (f"highest: {setting(best)} ({means[best]:.3g} Gbps, mean over d = {over} m)",
                          HOLDS if best == want else FAILS)
        out.append(family_claim(meta, f"[{panel}] a larger Rician factor (1 -> 10) gives higher throughput", judged))
        out.append(family_claim(meta, f"[{panel}] I=2 with K-factor 10 is the highest curve", highest))
    return out


def assess_lr(meta: dict, rows: list[dict]) -> list[dict]:
    out = []
    for panel, curves in steps_series(rows, "average_reward").items():
        finals = {c: float(v.mean(0)[-1]) for c, (_, v) in curves.items()}
        best = max(finals, key=finals.get)
        spread = (max(finals.values()) - min(finals.values())) / max(abs(max(finals.values())), 1e-12)
        verdict = HOLDS if "1e-3" in best else FAILS
        out.append(_claim(f"[{panel}] lr = 1e-3 gives the best average reward; 1e-2 and 1e-5 are worse",
                          ", ".join(f"{c}: {v:.4g}" for c, v in finals.items())
                          + f" (final average reward; spread {100 * spread:.2g} %)", verdict))
    return out


# ---- no-RIS baselines, geometries and regimes ------------------------------------------------------
GEOMETRIES = ("paper", "paper_aperture", "paper_ends", "paper_calibrated")
# Which regime a scenario puts the distance figures in (the Rician claim flips between them): with the direct
# link unblocked and the paper's budget every curve is far above 1 Gbps (direct-link dominated); with the direct
# link attenuated (paper_aperture) or the fitted extra loss (paper_calibrated) the curves cross 1 Gbps in 1-20 m.
REGIMES = {"paper": "direct-link dominated", "paper_ends": "direct-link dominated",
           "paper_aperture": "coverage edge", "paper_calibrated": "coverage edge", "paper_blocked": "coverage edge",
           "paper_multiray": "direct-link dominated"}


def panel_scenario(panel: str) -> str | None:
    """``scenario=<name>`` of a panel label (``"K=4 ..., scenario=paper_ends"`` -> ``paper_ends``), else None."""
    m = re.search(r"scenario=([A-Za-z0-9_]+)", panel)
    return m.group(1) if m else None


def _range_point(rows, panel: str, curve: str) -> float:
    """Point estimate of a curve's coverage range for ranking (NEVER -> 0, ABOVE -> d_max)."""
    dists, x = per_channel_matrix(rows, panel, curve)
    rng, status = coverage_range(dists, x.mean(dim=0))
    return 0.0 if int(status) == NEVER else float(rng)


def no_ris_curves(curves) -> list[str]:
    return [c for c in curves if "without RIS" in c]


def best_no_ris(rows, panel: str, curves) -> str | None:
    """The no-RIS curve that reaches farthest at the threshold (ties: the first), e.g. WMMSE without RIS."""
    cands = no_ris_curves(curves)
    return max(cands, key=lambda c: _range_point(rows, panel, c)) if cands else None


def assess_no_ris_baselines(meta: dict, rows: list[dict]) -> list[dict]:
    """The "+50 %" claim judged against the paper's ZF and against the strongest no-RIS precoder, for the AO
    reference and the DRL two-hop curves, and "+14 %" on the AO reference (the DRL forms are in
    :func:`assess_comparison`)."""
    out = []
    for panel, curves in distance_summary(rows).items():
        zf_base = find_curve(curves, "without RIS")
        best = best_no_ris(rows, panel, curves)
        for fam in ("AO", "DRL"):
            two = find_curve(curves, fam, "two hops")
            if two is None:
                continue
            if fam == "AO":
                out.append(_gain_claim(meta, rows, panel, two, zf_base, 0.50,
                                       f"[{panel}] two-hop AO ~ +50 % coverage range vs the paper's ZF without RIS"))
                out.append(_gain_claim(meta, rows, panel, two, find_curve(curves, "AO", "single hop"), 0.14,
                                       f"[{panel}] two-hop AO ~ +14 % coverage range vs single-hop AO"))
            if best is not None and len(no_ris_curves(curves)) > 1:
                out.append(_gain_claim(meta, rows, panel, two, best, 0.50,
                                       f"[{panel}] two-hop {fam} ~ +50 % coverage range vs the best no-RIS "
                                       f"precoder"))
    return out


def _with_regime(claims: list[dict]) -> list[dict]:
    """Tag each claim with its panel's regime (:data:`REGIMES`): ``[panel] claim (regime: coverage edge)``."""
    out = []
    for c in claims:
        name = panel_scenario(c["claim"].split("] ", 1)[0])
        regime = REGIMES.get(name or "", "")
        out.append(dict(c, claim=c["claim"] + (f" (regime: {regime})" if regime else "")))
    return out


def sinc2_db(bits: int) -> float:
    """10 log10 sinc^2(pi / 2^b): the asymptotic (large N, single user, LoS) SNR lost by b-bit uniform phase
    quantisation (Wu & Zhang, IEEE TCOM 2020): -3.92 / -0.91 / -0.22 dB for b = 1 / 2 / 3."""
    x = math.pi / 2 ** bits
    return 20 * math.log10(math.sin(x) / x)


def assess_hardware(meta: dict, rows: list[dict]) -> list[dict]:
    """fig_hardware: per family the dB lost at b bits, 10 log10(C_b / C_inf) (the SNR ratio at low SNR,
    where C ~ SNR / ln 2), next to 10 log10 sinc^2(pi / 2^b); ">= 3 bits costs < 0.25 dB" (Dong et al. 2022) on
    AO; and the CSI panel's ordering (a larger NMSE never helps) with the dB lost vs its smallest NMSE."""
    from .plotting import sweep_summary

    out = []
    for panel, fams in sweep_summary(meta, rows).items():
        key = next(p.get("x_key") for p in meta["figure"]["panels"] if p["label"] == panel)
        if key == "b":
            ref = ", ".join(f"b={b}: {sinc2_db(b):+.2f}" for b in (1, 2, 3))
            parts, verdicts, ao3 = [], [], None
            for fam, items in fams.items():
                by = {e["x"]: e["mean_sum_rate"] for e in items}
                cont = by.get("inf")
                lost = {b: 10 * math.log10(by[str(b)] / cont) for b in (1, 2, 3)
                        if str(b) in by and cont and cont > 0 and by[str(b)] > 0}
                if not lost:
                    continue
                parts.append(f"{fam}: " + ", ".join(f"b={b}: {v:+.2f}" for b, v in lost.items()))
                if fam.startswith("ZF"):
                    continue  # theta = 1 is on every grid: flat by construction, no quantisation to judge
                verdicts += [magnitude_verdict(-v, -sinc2_db(b)) for b, v in lost.items() if b < 3]
                ao3 = lost.get(3) if fam == "AO" else ao3
            verdict = (UNTESTABLE if not verdicts else HOLDS if all(v == HOLDS for v in verdicts)
                       else FAILS if all(v == FAILS for v in verdicts) else PARTLY)
            out.append(_claim(f"[{panel}] b-bit phases lose ~10 log10 sinc^2(pi / 2^b) dB (Wu & Zhang 2020; "
                              f"{ref} dB)", "dB lost vs continuous, 10 log10(C_b / C_inf): " + "; ".join(parts),
                              verdict))
            if ao3 is not None:
                out.append(_claim(f"[{panel}] >= 3 bits costs < 0.25 dB (Dong et al. 2022)",
                                  f"AO at b=3: {ao3:+.2f} dB", HOLDS if ao3 > -0.25 else FAILS))
        else:
            parts, ok, total = [], 0, 0
            for fam, items in fams.items():
                rates = [e["mean_sum_rate"] for e in items]
                total += 1
                ok += all(a >= b - 1e-9 for a, b in zip(rates, rates[1:]))
                if rates[0] > 0 and rates[-1] > 0:
                    parts.append(f"{fam}: {10 * math.log10(rates[-1] / rates[0]):+.2f} dB at {key}={items[-1]['x']} "
                                 f"vs {items[0]['x']}")
            out.append(_claim(f"[{panel}] a larger CSI error never raises the sum rate", "; ".join(parts),
                              ordering_verdict(ok, total)))
    return out


def assess_wideband(meta: dict, rows: list[dict]) -> list[dict]:
    """fig_wideband: :func:`ris_thz.experiments.wideband.assess_wideband`."""
    from .wideband import assess_wideband as assess

    return assess(meta, rows)


def wideband_table_lines(meta: dict, rows: list[dict]) -> list[str]:
    """fig_wideband's tables (:func:`ris_thz.experiments.wideband.table_lines`)."""
    from .wideband import table_lines

    return table_lines(meta, rows)


def assess_raytraced(meta: dict, rows: list[dict]) -> list[dict]:
    """fig_raytraced: :func:`ris_thz.experiments.raytraced.assess_raytraced`."""
    from .raytraced import assess_raytraced as assess

    return assess(meta, rows)


def assess_routing(meta: dict, rows: list[dict]) -> list[dict]:
    """fig_routing (:mod:`ris_thz.experiments.routing`), per panel, from the rows: (1) the claim "per-user routing recovers the two-hop advantage the fixed chain
    loses": holds if at some R >= 2 the routed curve (method ``route``) covers >= :data:`~.routing.COVERAGE_MARGIN` more of
    the users than the fixed chain *and* >= :data:`~.routing.TWO_HOP_SHARE` of its users are on two-hop routes; partly if
    it uses two-hop routes that much without that coverage gain; does not hold if it (almost) never routes over
    two hops (a coverage gain of one-hop routes is then not the claimed mechanism; the numbers say it); (2)
    "routing never covers fewer users than the fixed chain" (an ordering over R)."""
    from .routing import COVERAGE_MARGIN, TWO_HOP_SHARE, figure_table, routed_curve

    table = figure_table(meta, rows)
    methods = {r["curve"]: r["method"] for r in rows}
    claims = []
    for panel in dict.fromkeys(e["panel"] for e in table):
        items = [e for e in table if e["panel"] == panel]
        curves = list(dict.fromkeys(e["curve"] for e in items))
        routed = routed_curve(curves, methods)
        fixed = next((c for c in curves if methods.get(c) == "fixed_chain"), None)
        if routed is None or fixed is None:
            continue
        by = {(e["curve"], e["num_ris"]): e for e in items}
        rs = sorted(R for (c, R) in by if c == routed and (fixed, R) in by)
        gains = {R: by[(routed, R)]["coverage"] - by[(fixed, R)]["coverage"] for R in rs}
        two = {R: by[(routed, R)]["two_hop_share"] for R in rs}
        multi = [R for R in rs if R >= 2]
        both = [R for R in multi if gains[R] >= COVERAGE_MARGIN and two[R] >= TWO_HOP_SHARE]
        two_hop = [R for R in multi if two[R] >= TWO_HOP_SHARE]  # without them a coverage gain is not the claim's
        verdict = UNTESTABLE if not multi else HOLDS if both else PARTLY if two_hop else FAILS
        ours = "; ".join(f"R={R}: coverage {by[(routed, R)]['coverage']:.2f} vs {by[(fixed, R)]['coverage']:.2f} "
                         f"({100 * gains[R]:+.0f} pts), two-hop routes {100 * two[R]:.0f} % of users"
                         for R in rs)
        claims.append({"claim": f"[{panel}] per-user routing recovers the two-hop advantage the fixed chain loses "
                                f"(>= {100 * COVERAGE_MARGIN:.0f} pts coverage and >= {100 * TWO_HOP_SHARE:.0f} % "
                                "two-hop routes at some R >= 2)", "ours": ours, "verdict": verdict})
        ok = sum(gains[R] >= 0 for R in rs)
        claims.append({"claim": f"[{panel}] routing never covers fewer users than the fixed chain",
                       "ours": f"{ok} of {len(rs)} R values", "verdict": ordering_verdict(ok, len(rs))})
    return claims


ASSESSORS: dict[str, Callable] = {
    "fig_comparison": lambda m, r: assess_comparison(m, r) + assess_no_ris_baselines(m, r),
    "fig_settings": assess_settings, "fig_power": assess_power,
    "fig_cdf": assess_cdf, "fig_rician": lambda m, r: _with_regime(assess_rician(m, r)), "fig_lr": assess_lr,
    "fig_hardware": assess_hardware,
    "fig_wideband": lambda m, r: assess_wideband(m, r),
    "fig_raytraced": lambda m, r: assess_raytraced(m, r),
    "fig_routing": lambda m, r: assess_routing(m, r),
}


# ---- per-geometry verdicts and the headline ------------------------------------------------------------
HEADLINE_CLAIMS = [
    ("+50 % range vs the paper's ZF (two-hop DRL)", "two-hop DRL ~ +50 % coverage range vs ZF without RIS"),
    ("+50 % range vs the paper's ZF (two-hop AO)", "two-hop AO ~ +50 % coverage range vs the paper's ZF"),
    ("+50 % range vs the best no-RIS (two-hop DRL)", "two-hop DRL ~ +50 % coverage range vs the best no-RIS"),
    ("+50 % range vs the best no-RIS (two-hop AO)", "two-hop AO ~ +50 % coverage range vs the best no-RIS"),
    ("+14 % range vs one hop (DRL)", "two-hop DRL ~ +14 % coverage range vs single hop"),
    ("+14 % range vs one hop (AO)", "two-hop AO ~ +14 % coverage range vs single-hop AO"),
    ("N_i 64 -> 128: +38 % distance", "N_i 64 -> 128 gives ~ +38 % transmission distance"),
    ("Rician 1 -> 10 raises throughput", "a larger Rician factor (1 -> 10) gives higher throughput"),
]


def _short_panel(panel: str) -> str:
    m = re.search(r"K=(\d+)", panel)
    return f"K={m.group(1)}" if m else panel


def geometry_table(claims: list[dict]) -> tuple[list[str], dict]:
    """Markdown rows (headline claim x geometry) of the verdicts, and {(claim, geometry): [verdicts]}."""
    cells: dict = {}
    for c in claims:
        head, _, rest = c["claim"].partition("] ")
        panel = head.lstrip("[")
        geo = panel_scenario(panel)
        for name, needle in HEADLINE_CLAIMS:
            if geo in GEOMETRIES and rest.startswith(needle):
                cells.setdefault((name, geo), []).append(f"{c['verdict']} ({_short_panel(panel)})")
    lines = ["| claim | " + " | ".join(f"`{g}`" for g in GEOMETRIES) + " |",
             "|---|" + "---|" * len(GEOMETRIES)]
    for name, _ in HEADLINE_CLAIMS:
        row = [("; ".join(cells[(name, g)]) if (name, g) in cells else "—") for g in GEOMETRIES]
        if any(r != "—" for r in row):
            lines.append(f"| {name} | " + " | ".join(row) + " |")
    return lines, cells


def headline_paragraph(cells: dict) -> str:
    """One quotable paragraph: under which geometry (assumptions) each headline claim holds in this run."""
    def where(name: str) -> str:
        geos = [g for g in GEOMETRIES if any(v.startswith(HOLDS) for v in cells.get((name, g), []))]
        tested = [g for g in GEOMETRIES if (name, g) in cells]
        if not tested:
            return "not run"
        return ("holds under " + ", ".join(f"`{g}`" for g in geos)) if geos else (
            "holds under none of " + ", ".join(f"`{g}`" for g in tested))

    parts = [f"{name}: {where(name)}" for name, _ in HEADLINE_CLAIMS if any(k[0] == name for k in cells)]
    return ("**Headline (quotable).** With the paper's stated budget and an unblocked direct link (`paper`, "
            "`paper_ends`) every curve stays above 1 Gbps far beyond 20 m, so its 1-20 m coverage claims are not "
            "testable there; they become measurable only with a blocked/attenuated direct link (`paper_aperture`) "
            "or with the extra loss the 1-20 m axis implies (`paper_calibrated`, fitted below). A second hop beats "
            "one hop only when the RISs sit next to the BS and the users (`placement=ends`), never in the midpoint "
            "`chain`; and at the coverage edge the no-RIS baseline depends on the precoder (WMMSE reaches farther "
            "than the paper's ZF), so \"+50 %\" must name its baseline. In this run: " + "; ".join(parts) + ".")


@functools.lru_cache(maxsize=1)  # the fit check bisects three link budgets (~10-30 s); one per process
def calibration_lines() -> tuple[str, ...]:
    """REPORT section: the fitted ``extra_loss_db`` of ``paper_calibrated`` with its crossings and residuals,
    and the single-user LoS link-budget table, both recomputed with the project's functions (~30 s)."""
    from . import calibrate

    check = calibrate.calibration_check()
    lines = ["## Calibration: `scenario=paper_calibrated` and the single-user link budget", "",
             f"`extra_loss_db` = **{check['extra_loss_db']:.2f} dB** (receiver-side, on every path into a user; "
             f"= a noise figure that much higher), fitted once by `python -m ris_thz.experiments.calibrate --write`: "
             f"least squares in log10 distance of the single-user pure-LoS 1 Gbps crossings of `paper_ends` "
             f"(N_i = 128, M = 8, 10 W; MRT + aligned RIS chain) to the paper-implied targets (two hops at "
             f"{check['anchor_m']:g} m, the axis end; no RIS at /1.5, one hop at /1.14), every crossing <= 20 m "
             f"(the constraint binds). Crossings and residuals at the stored value:", ""]
    lines += calibrate.residual_lines(check)
    lines += ["", "Link budget (single user, pure LoS, N_i = 128 unless noted, M = 8, 10 W, BS spacing "
              "lambda/2; 1 Gbps = SNR -12.26 dB; bisection on the distance):", ""]
    lines += calibrate.table_lines(calibrate.link_budget_rows(check["extra_loss_db"]))
    return tuple(lines + [""])


# ---- the document --------------------------------------------------------------------------------------
def figure_section(fig_dir: Path) -> tuple[str, list[dict]]:
    meta, rows = load_figure(fig_dir)
    spec = meta["figure"]
    name = spec["name"]
    lines = [f"## {name} — {spec['title']}", "",
             f"![{name}]({name}/{slug(name)}.png)", "",
             f"Paper: `{spec.get('paper_ref', '')}`. Data: `{name}/{meta['csv']}`; resolved configs: "
             f"`{name}/config.yaml`, `{name}/configs/`; scenario top views: `{name}/scenario_*.png`. "
             f"Wall time {meta['wall_s']:.0f} s (scale={meta['scale']}).", "", "**Settings and assumptions**", ""]
    k = meta["knobs"]
    lines.append(f"- base knobs: I={k['hop']}, K={k['users']}, M={k['antennas']}, N_i={k['ris_elements']}, "
                 f"P_t={k['tx_power_w']} W, K-factor={k['rician_k']}, lr={k['lr']} (panels/curves override these)")
    for p in meta["panels"]:
        s = p["scenario"]
        block = (f"direct link blocked with probability {s['blockage_probability']}" if s["blockage_probability"]
                 else f"direct link extra loss {s['direct_blockage_db']:g} dB")
        lines.append(f"- panel *{p['label']}*: scenario `{s['name']}`, RIS elements `{s['element_model']}`, {block}, "
                     f"noise figure {s['noise_figure_db']:g} dB, placement `{s['placement']}`, "
                     f"{s['wavefront']} wavefront, {s['small_scale']} fading, "
                     f"{s['frequency_hz'] / 1e9:g} GHz / {s['bandwidth_hz'] / 1e9:g} GHz")
    b = meta["budget"]
    agent = meta.get("agent", {"name": "?", "gamma": "?"})
    env = meta["env"]
    action = (f"action mode `{env['action_mode']}`"
              + (f" (actor outputs the phases, precoder `{env.get('phases_precoder')}` in closed form)"
                 if env["action_mode"] == "phases" else " (actor outputs F and every Phi_i, the paper's)"))
    drl_line = (f"- DRL: DDPG `agent={agent['name']}` (gamma {agent.get('gamma', '?')}, `ris_thz.train.run`), "
                f"mode `{meta['mode']}` (learns on the evaluation channel set "
                f"itself; result per channel = best feasible action within the budget), budget "
                f"{b['episodes']} episode(s) x {b['episode_steps']} steps, {b['init_random_frames']} random frames, "
                f"networks actor {meta['network']['actor_hidden']} / critic {meta['network']['critic_hidden']}, "
                f"{action}, init `{env['init']}`")
    curves = [c for p in spec.get("panels", []) for c in p.get("curves", [])]
    if spec["kind"] == "distance":
        drl_d = spec.get("drl_distances") or spec.get("distances")
        drl_line += (f"; one run per distance at d = {drl_d} m (classical schemes at d = {spec['distances']} m), "
                     f"{spec['num_channels']} channels per distance")
    else:
        drl_line += f"; seeds {spec['seeds']}, {spec['num_channels']} online channels"
    if spec["kind"] not in ("distance", "wideband", "raytraced", "routing") or any(c.get("method") == "drl" for c in curves):
        lines.append(drl_line)
    if spec["kind"] == "distance" and uses_policy(meta):
        lines.append(policy_line(meta))
    if spec.get("solver_options"):
        lines.append(f"- classical solver options: `{spec['solver_options']}`")
    for note in spec.get("notes", []):
        lines.append(f"- {note}")
    if spec["kind"] == "distance" and not all(p.get("x_key") for p in spec.get("panels", [])):  # sweeps: no d axis
        lines += ["", f"**Coverage range at {spec.get('threshold_gbps', 1.0):g} Gbps** (linear interpolation; "
                      f"95 % bootstrap CI over channels, {spec.get('bootstrap', 1000)} resamples)", "",
                  "| panel | curve | range |", "|---|---|---|"]
        lines += [f"| {c['panel']} | {c['curve']} | {c['text']} |" for c in coverage_rows(meta, rows)]
    if spec["kind"] == "wideband":  # throughput / range table per bandwidth and N_i
        lines += wideband_table_lines(meta, rows)
    if spec["kind"] == "raytraced":  # what is traced / modelled, throughput in and out of LoS
        from .raytraced import table_lines as raytraced_table_lines

        lines += raytraced_table_lines(meta, rows)
    if spec["kind"] == "routing":  # coverage / range / hops per R
        from .routing import table_lines as routing_table_lines

        lines += routing_table_lines(meta, rows)
    claims = ASSESSORS.get(name, lambda m, r: [])(meta, rows)
    lines += ["", "**Paper's claims vs ours**", "", "| claim (paper) | ours (measured) | verdict |", "|---|---|---|"]
    lines += [f"| {c['claim']} | {c['ours']} | **{c['verdict']}** |" for c in claims]
    return "\n".join(lines) + "\n", [{"figure": name, **c} for c in claims]


PREAMBLE = """# Reproduction report: Huang et al., multi-hop RIS THz, DRL hybrid beamforming

Generated by `python -m ris_thz.figures` (scale **{scale}**) from the CSVs in this directory; re-create the PNGs
and this file without re-running anything with `python -m ris_thz.figures replot={dir}`.

## Physics in plain words (read first)

- **The literal `paper` scenario (isotropic-element per-hop Friis, direct link unblocked) is dominated by the
  direct BS-user link.** A 10 m direct link gives ~28 dB SNR, a single 128-element RIS at 5+5 m about -12 dB
  and two isotropic RIS hops about -76 dB (physics reference, single user): RIS paths add almost nothing and
  two hops are hopeless; where every curve stays above 1 Gbps over 1-20 m the coverage claims are reported as
  *not testable* (see the coverage tables).
- `scenario=paper_aperture` (physical element aperture (2 lambda)^2, ~34 dB per surface better, and a direct link
  attenuated by 40 dB) is the physically motivated alternative where the RIS chain matters.
- The paper's K=32 > M=8 makes zero forcing infeasible; the K=32 panels substitute RZF (named in the legend),
  and K=4 panels are the feasible variant with the paper's ZF.
- The distance figures' DRL curves are one held-out policy per curve (the learner of `figure.policy`), trained
  on fresh channels spread over the figure's distance axis (`figure.policy.distance_range`, default [min, max]
  of the plotted distances) and then run, one deterministic action per channel, on the same channels as the
  classical curves at every distance: one policy serves the whole axis, no plotted point is out of its training
  range. At quick scale each policy gets a few dozen
  updates on 2 shared CPU cores. The reward figures (fig_power, fig_lr, fig_cdf) are online DDPG runs of a few
  hundred env steps, against the paper's 5000 x 20000: read them as "what a short online DDPG run finds", not as
  the paper's converged agent.
- fig_settings and fig_rician draw an AO reference curve (dashed, same colour) next to every DRL curve, with the
  same overrides on the same channels; their claims are judged on both families and the verdict names the family
  ("holds (AO) / does not hold (DRL, 40 steps)"): AO says what the physics allows, DRL what the short run found.

## Summary: claim -> ours -> verdict

| figure | claim (paper) | ours (measured) | verdict |
|---|---|---|---|
"""


def write_report(root: Path, fig_dirs: list[Path], scale: str) -> Path:
    from ..rundir import write_text_atomic

    sections, claims = [], []
    for d in fig_dirs:
        text, c = figure_section(d)
        sections.append(text)
        claims += c
    head = PREAMBLE.format(scale=scale, dir=root)
    geo_lines, cells = geometry_table(claims)
    top = ""
    if cells:
        top = (headline_paragraph(cells) + "\n\n## Verdicts per geometry (headline claims)\n\n"
               + "\n".join(geo_lines) + "\n\n")
        head = head.replace("## Physics in plain words (read first)", top + "## Physics in plain words (read first)")
    table = "".join(f"| {c['figure']} | {c['claim']} | {c['ours']} | **{c['verdict']}** |\n" for c in claims)
    calib = "\n".join(calibration_lines()) + "\n" if uses_new_geometries(fig_dirs) else ""
    path = Path(root) / "REPORT.md"
    write_text_atomic(path, head + table + "\n" + calib + "\n".join(sections))
    return path


def uses_new_geometries(fig_dirs) -> bool:
    """Whether any panel of these figures runs ``paper_ends`` or ``paper_calibrated`` (then REPORT.md carries the
    calibration section)."""
    import json

    for d in fig_dirs:
        meta = json.loads((Path(d) / "figure.json").read_text())
        if any(p["scenario"]["name"] in ("paper_ends", "paper_calibrated") for p in meta.get("panels", [])):
            return True
    return False
