"""A learner's result beside the classical schemes and random search on the same held-out channels.

:func:`policy_summary` builds ``summary.json``'s body; :func:`format_summary` the one-screen report. Keys kept
stable for scripts: ``schemes.<name>.mean_sum_rate``, ``ratio_to``, ``ratio_to_best_classical``,
``policy_single_action.mean_sum_rate``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from ..channel import Channels, make_generator
from ..channel.csi import csi_label
from ..config import OBJECTIVES
from .schemes import run_schemes, scheme_rows, summarize


def random_search(channels: Channels, tries: int, *, power: float, seed: int, precoder: str = "auto",
                  estimates: Channels | None = None) -> tuple[torch.Tensor, float]:
    """(best sum rate [B] over ``tries`` random phase draws, ms per channel): ``solve("random", tries=T)``,
    each draw with ``precoder`` (the learner's own, so that only the phases differ); ``estimates``: imperfect
    CSI (the draws are ranked and designed on it, scored on ``channels``)."""
    from ..beamforming import solve

    t0 = time.perf_counter()
    rate = solve("random", channels, power=power, generator=make_generator(seed, channels.device),
                 tries=int(tries), precoder=precoder, design_channels=estimates).sum_rate.double().cpu()
    return rate, 1e3 * (time.perf_counter() - t0) / channels.batch_size


def refinement(channels: Channels, phases: list[torch.Tensor], *, solver: str, iters: int, power: float,
               seed: int, estimates: Channels | None = None) -> dict[str, Any]:
    """``iters`` iterations of ``solver`` (``ao`` | ``rcg``, one start) from the policy's ``phases`` (I tensors
    [B, N_i]) and from one uniform random start: what the learned start is worth at equal classical effort."""
    from ..beamforming import solve

    # one start, exactly k iterations (no early stop), and what they reach even below theta = 1
    options = {"restarts": 1, "max_iters": int(iters), "theta_one_floor": False}
    if solver == "rcg":
        options["polish_iters"] = 0  # k gradient steps and nothing else
    else:
        options.update(tol=0.0, patience=int(iters) + 1)
    out: dict[str, Any] = {"solver": solver, "iterations": int(iters)}
    for key, start in (("policy_start", {"phases": phases}), ("random_start", {"phase_init": "random"})):
        t0 = time.perf_counter()
        rate = solve(solver, channels, power=power, generator=make_generator(seed, channels.device),
                     design_channels=estimates, **start, **options).sum_rate.double().cpu()
        out[key] = {"mean_sum_rate": float(rate.mean()),
                    "ms_per_channel": 1e3 * (time.perf_counter() - t0) / channels.batch_size}
    return out


EQUAL_TIME_AO_ITERS = (1, 2, 4, 8, 16, 32, 64)  # AO iteration counts tried against the policy's time
EQUAL_TIME_ALIGN_ROUNDS = (0, 1, 2, 3, 5, 10)  # align rounds tried (10 = the scheme's default)


def equal_time(channels: Channels, budget_ms: float, *, power: float, seed: int,
               estimates: Channels | None = None) -> dict[str, Any]:
    """AO and ``align`` stopped at the policy's own wall time per channel: "faster" and "better" as
    separate numbers. AO runs from theta = 1 (one start, no screening, exactly k iterations) for k in
    :data:`EQUAL_TIME_AO_ITERS`, ``align`` with r rounds (its choice among the K chains by the RZF sum rate, the
    cheap closed form: with WMMSE it costs ~1 s per channel at K = 32) for r in
    :data:`EQUAL_TIME_ALIGN_ROUNDS`; each keeps the largest setting whose measured ms per channel fits
    ``budget_ms`` (``within_budget`` false: even the smallest did not, its numbers are given)."""
    from ..beamforming import solve

    def largest_within(name: str, key: str, values, options) -> dict[str, Any]:
        kept = None
        for v in values:
            t0 = time.perf_counter()
            rate = solve(name, channels, power=power, generator=make_generator(seed, channels.device),
                         design_channels=estimates, **options(v)).sum_rate.double().cpu()
            ms = 1e3 * (time.perf_counter() - t0) / channels.batch_size
            if kept is not None and ms > budget_ms:
                break
            kept = {key: int(v), "mean_sum_rate": float(rate.mean()), "ms_per_channel": ms,
                    "within_budget": bool(ms <= budget_ms)}
            if ms > budget_ms:
                break
        return kept

    ao = lambda k: {"phase_init": "ones", "restarts": 1, "screen": 1, "max_iters": k, "tol": 0.0,  # noqa: E731
                    "patience": k + 1, "theta_one_floor": False}
    return {"budget_ms_per_channel": float(budget_ms),
            "ao": largest_within("ao", "iterations", EQUAL_TIME_AO_ITERS, ao),
            "align": largest_within("align", "rounds", EQUAL_TIME_ALIGN_ROUNDS,
                                    lambda r: {"rounds": r, "precoder": "wmmse3"})}


def policy_summary(*, label: str, mode: str, channels: Channels, seed: int, power: float, bandwidth_hz: float,
                   schemes: Sequence[str], policy_rate: torch.Tensor, policy_ms: float, single_rate: torch.Tensor,
                   tries: int, refine_steps: int, precoder: str = "auto", single_phases: list | None = None,
                   polish_solver: str = "ao", polish_iters: int = 0, estimates: Channels | None = None,
                   csi=None, single_timing: dict | None = None) -> dict[str, Any]:
    """The learner's result ``policy_rate`` [B] (best-of-T or single action, as its mode defines) and its
    ``single_rate`` [B] (one deterministic action, phases ``single_phases``) beside ``schemes``, random search
    with ``tries`` draws (the same number of evaluated actions, each with the learner's ``precoder``) and, with
    ``polish_iters`` > 0, :func:`refinement` of the single action, on ``channels`` (seed ``seed``).
    ``estimates`` / ``csi``: imperfect CSI -- every scheme designs on the estimate and is scored on ``channels``
    (the learner's rates must be so too); the summary's ``csi`` names the setting. ``single_timing``: the single
    action's ``inference_ms_per_channel`` / ``load_ms`` (:func:`ris_thz.training.evaluate_policy`); then AO and
    ``align`` at that time per channel are reported too (:func:`equal_time`)."""
    skipped: dict[str, str] = {}
    rows = run_schemes(channels, list(schemes), power=power, bandwidth_hz=bandwidth_hz, seed=seed, skipped=skipped,
                       estimates=estimates, csi=csi)
    if channels.num_hops > 0 and tries > 0:
        rs, ms_rs = random_search(channels, tries, power=power, seed=seed + 1, precoder=precoder, estimates=estimates)
        rows += scheme_rows(f"random_search_{tries}", rs, bandwidth_hz=bandwidth_hz, solve_time_ms=ms_rs, csi=csi)
    rows += scheme_rows(label, policy_rate, bandwidth_hz=bandwidth_hz, solve_time_ms=policy_ms, csi=csi)
    table = scheme_table(rows)
    summary: dict[str, Any] = {"mode": mode, "label": label, "eval_channels": channels.batch_size, "eval_seed": seed,
                               "eval_refine_steps": int(refine_steps), "schemes": table, "skipped_schemes": skipped,
                               "csi": csi_label(csi)}
    classical, comparison = learner_comparison(table, label)
    summary.update(comparison)
    # The learned mapping itself: one deterministic action (no noise, no best-of-T), next to one uniform random
    # phase draw with the learner's precoder.
    entry: dict[str, Any] = {"mean_sum_rate": float(single_rate.double().mean())}
    if channels.num_hops > 0:
        rs1, _ = random_search(channels, 1, power=power, seed=seed + 2, precoder=precoder, estimates=estimates)
        entry["random_phases_mean_sum_rate"] = float(rs1.double().mean())
    if classical:
        entry["ratio_to"] = ratios(entry["mean_sum_rate"], classical)
    if single_timing:
        entry["ms_per_channel"] = float(single_timing["inference_ms_per_channel"])
        entry["load_ms"] = float(single_timing["load_ms"])
    summary["policy_single_action"] = entry
    if single_timing and channels.num_hops > 0:
        eq = equal_time(channels, entry["ms_per_channel"], power=power, seed=seed + 4, estimates=estimates)
        if "ao" in table and table["ao"]["mean_sum_rate"] > 0:
            for key in ("ao", "align"):
                eq[key]["ratio_to_ao"] = eq[key]["mean_sum_rate"] / table["ao"]["mean_sum_rate"]
            entry["ratio_to_ao"] = entry["mean_sum_rate"] / table["ao"]["mean_sum_rate"]
        summary["equal_time"] = eq
    if polish_iters > 0 and single_phases and channels.num_hops > 0:
        polished = refinement(channels, single_phases, solver=polish_solver, iters=polish_iters, power=power,
                              seed=seed + 3, estimates=estimates)
        if "ao" in table and table["ao"]["mean_sum_rate"] > 0:
            for key in ("policy_start", "random_start"):
                polished[key]["ratio_to_ao"] = polished[key]["mean_sum_rate"] / table["ao"]["mean_sum_rate"]
        summary["policy_refined"] = polished
    if channels.num_hops > 0:
        summary["theta_one"] = theta_one_context(channels, table, power=power, seed=seed, label=label,
                                                 single=entry["mean_sum_rate"], estimates=estimates)
    return summary


def scheme_table(rows: list[dict]) -> dict[str, dict]:
    """results.csv rows -> {scheme: its summary (mean sum rate, CI, ms ...)}, the summary's ``schemes``."""
    return {s["scheme"]: {k: v for k, v in s.items() if k not in ("scheme", "distance_m")} for s in summarize(rows)}


def learner_comparison(table: dict, label: str) -> tuple[dict, dict[str, Any]]:
    """(the classical rows of ``table`` -- neither the learner ``label`` nor random search --, the summary entries
    comparing the learner's mean rate with them: ``best_classical``, ``ratio_to_best_classical``, ``ratio_to``
    and ``ratio_to_random_search``, where they exist)."""
    classical = {k: v for k, v in table.items() if k != label and not k.startswith("random_search")}
    out: dict[str, Any] = {}
    learned = table[label]["mean_sum_rate"]
    if classical:
        best_name = max(classical, key=lambda k: classical[k]["mean_sum_rate"])
        out["best_classical"] = best_name
        out["ratio_to_best_classical"] = learned / classical[best_name]["mean_sum_rate"]
        out["ratio_to"] = ratios(learned, classical)
    searched = [k for k in table if k.startswith("random_search")]
    if searched:
        out["ratio_to_random_search"] = learned / table[searched[0]]["mean_sum_rate"]
    return classical, out


def theta_one_entry(table: dict, *, reference: str, rate: float, label: str, single: float) -> dict[str, Any]:
    """The summary's ``theta_one``: every mean sum rate of ``table`` and the learner's single action as a ratio
    to the theta = 1 reference ``rate`` (named ``reference``)."""
    out: dict[str, Any] = {"reference": reference, "mean_sum_rate": rate}
    if rate > 0:
        out["ratio"] = {k: v["mean_sum_rate"] / rate for k, v in table.items()}
        out["ratio"][f"{label} single action"] = single / rate
    return out


def theta_one_context(channels: Channels, table: dict, *, power: float, seed: int, label: str,
                      single: float, estimates: Channels | None = None) -> dict[str, Any]:
    """What the RIS adds on these channels: every mean sum rate as a ratio to the closed-form precoder with
    theta = 1 (``zf_wf`` for K <= M, else ``rzf``), so a ratio to AO is never read without its context."""
    from ..beamforming import solve
    from ..beamforming.linear import closed_form_name

    name = closed_form_name(channels.num_users, channels.num_antennas)
    if name in table:
        ref = table[name]["mean_sum_rate"]
    else:
        ref = float(solve(name, channels, power=power, generator=make_generator(seed, channels.device),
                          phase_init="ones", design_channels=estimates).sum_rate.double().mean())
    return theta_one_entry(table, reference=f"{name} (theta=1)", rate=ref, label=label, single=single)


def ratios(value: float, schemes: dict[str, dict]) -> dict[str, float]:
    """``value`` / mean sum rate of every scheme with a positive mean."""
    return {k: value / v["mean_sum_rate"] for k, v in schemes.items() if v["mean_sum_rate"] > 0}


def format_summary(summary: dict, out: Path) -> str:
    """The one-screen report printed at the end of a training run."""
    label = summary["label"]
    lines = [f"\n{'scheme':<16} {'sum rate [bit/s/Hz]':>22} {'throughput [Gbps]':>18}", "-" * 58]
    for name, s in summary["schemes"].items():
        mark = " <-" if name == label else ""
        lines.append(f"{name:<16} {s['mean_sum_rate']:>13.3f} ± {s['ci95_sum_rate']:<6.3f} "
                     f"{s['mean_throughput_gbps']:>18.3f}{mark}")
    single = summary.get("policy_single_action")
    if single:
        extra = (f" (one random phase draw: {single['random_phases_mean_sum_rate']:.3f})"
                 if "random_phases_mean_sum_rate" in single else "")
        ms = f", {single['ms_per_channel']:.2f} ms/channel" if "ms_per_channel" in single else ""
        lines.append(f"{'policy, 1 action':<16} {single['mean_sum_rate']:>13.3f}   deterministic, no search{ms}{extra}")
    eq = summary.get("equal_time")
    if eq:
        for name, key in (("ao", "iterations"), ("align", "rounds")):
            p = eq[name]
            fit = "" if p["within_budget"] else " (over the policy's time: its smallest setting)"
            vs_ao = f" = {p['ratio_to_ao']:.3f} of full ao" if "ratio_to_ao" in p else ""
            lines.append(f"{name + ' equal time':<16} {p['mean_sum_rate']:>13.3f}   {p[key]} {key}, "
                         f"{p['ms_per_channel']:.2f} ms/channel{fit}{vs_ao}")
    polished = summary.get("policy_refined")
    if polished:
        steps = f"{polished['iterations']} {polished['solver']}"
        for key, start in (("policy_start", "policy"), ("random_start", "random")):
            p = polished[key]
            vs_ao = f" = {p['ratio_to_ao']:.3f} of full ao" if "ratio_to_ao" in p else ""
            lines.append(f"{start + ' + ' + steps:<16} {p['mean_sum_rate']:>13.3f}   "
                         f"{p['ms_per_channel']:.1f} ms/channel from {'its' if start == 'policy' else 'one random'} "
                         f"start{vs_ao}")
    if "ratio_to_best_classical" in summary:
        lines.append(f"\n{label} / {summary['best_classical']} (best classical) = {summary['ratio_to_best_classical']:.3f}")
    ctx = summary.get("theta_one")
    if ctx and "ratio" in ctx:
        best = summary.get("best_classical")
        parts = [f"{best} {ctx['ratio'][best]:.2f}x"] if best else []
        parts += [f"{label} {ctx['ratio'][label]:.2f}x", f"single action {ctx['ratio'][label + ' single action']:.2f}x"]
        lines.append(f"what the RIS adds, relative to {ctx['reference']} = {ctx['mean_sum_rate']:.3f}: " + ", ".join(parts))
    t = summary.get("train", {})
    if t.get("env_steps_per_s"):
        lines.append(f"trained {t['env_steps']} env steps ({t['frames']} frames, {t['updates']} updates); "
                     f"{t['frames_per_s']:.0f} frames/s, {t['updates_per_s']:.1f} updates/s this session")
    ph = summary.get("phase_seconds")
    if ph:
        each = ", ".join(f"{k} {v:.1f} s" for k, v in sorted(ph["schemes"].items(), key=lambda kv: -kv[1]))
        lines.append(f"wall time: train {ph['train']:.1f} s, evaluate {ph['evaluate']:.1f} s ({each})")
    for name, why in summary.get("skipped_schemes", {}).items():
        lines.append(f"skipped {name}: {why}")
    csi = summary.get("csi") or {}
    if csi.get("csi_nmse"):
        lines.append(f"CSI: estimate with NMSE {csi['csi_nmse']:g} ({10 * math.log10(csi['csi_nmse']):.1f} dB), model "
                     f"{csi['csi_model']}: every scheme and the policy design on it, rates scored on the true channels")
    wb = summary.get("wideband")
    if wb:
        lines.append(f"wideband: {wb['subcarriers']} subcarriers; every rate is the {wb['rate']}"
                     + ("; the learner and random search act on true-time-delay elements (scenario.ris_ttd)"
                        if wb.get("ris_ttd") else ""))
    lines.append(f"run dir: {out}")
    return "\n".join(lines)


def objective_value(summary: dict, objective: str) -> float:
    """The number the train app returns to a Hydra sweeper, from its summary (``objective``, :data:`OBJECTIVES`):
    ``ratio`` -- the held-out single action (one deterministic step, no search) over the best classical scheme
    of the run, ``policy_single_action.ratio_to[best_classical]``; ``rate`` -- that action's mean sum rate
    (bit/s/Hz); ``policy_plus_ao`` -- that action refined by ``budget.eval_polish_iters`` AO iterations
    (``policy_refined.policy_start``) over the same best classical scheme. A ValueError naming ``objective``
    when the summary lacks it or it is not finite: a sweeper must never get a made-up score."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {objective!r}")
    single = summary.get("policy_single_action") or {}
    best = summary.get("best_classical")
    if objective == "rate":
        value, missing = single.get("mean_sum_rate"), "policy_single_action.mean_sum_rate"
    elif objective == "ratio":
        value, missing = (single.get("ratio_to") or {}).get(best), "a best classical scheme (none was evaluated)"
    else:
        refined = summary.get("policy_refined") or {}
        rate = (refined.get("policy_start") or {}).get("mean_sum_rate") if refined.get("solver") == "ao" else None
        best_rate = summary["schemes"][best]["mean_sum_rate"] if best else None
        value = rate / best_rate if rate is not None and best_rate else None
        missing = "policy_refined (an AO refinement of the single action) and a best classical scheme"
    if value is None:
        raise ValueError(f"objective: {objective} is not in this run's summary: it has no {missing}")
    if not math.isfinite(value):
        raise ValueError(f"objective: {objective} of this run is {value!r}, not a finite number")
    return float(value)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def key_metrics(summary: dict) -> dict[str, float]:
    """The numbers a sweep table shows from a job's ``summary.json``: a training run's single action, result
    and ratios (to the best classical scheme, AO, random search, theta = 1); an evaluation's mean sum rate per
    scheme at its first distance."""
    out: dict[str, float] = {}
    label = summary.get("label")
    schemes = summary.get("schemes") or {}
    if label and label in schemes:  # a training run
        out["mean_sum_rate"] = schemes[label].get("mean_sum_rate")
        single = summary.get("policy_single_action") or {}
        out["single_action_sum_rate"] = single.get("mean_sum_rate")
        for scheme, ratio in (single.get("ratio_to") or {}).items():
            out[f"single_action_ratio_to_{scheme}"] = ratio
        out["ratio_to_best_classical"] = summary.get("ratio_to_best_classical")
        out["ratio_to_random_search"] = summary.get("ratio_to_random_search")
        out["ratio_to_theta_one"] = (summary.get("theta_one") or {}).get("ratio")
        out["train_seconds"] = (summary.get("train") or {}).get("seconds_this_session")
    else:  # an evaluation: rows of {distance_m, scheme, mean_sum_rate, ...}; the first distance's
        rows = summary.get("summary") or []
        first = rows[0].get("distance_m") if rows and isinstance(rows[0], dict) else None
        for row in rows:
            if isinstance(row, dict) and row.get("distance_m") == first:
                out[f"{row.get('scheme')}_mean_sum_rate"] = row.get("mean_sum_rate")
    return {k: float(v) for k, v in out.items() if _finite(v)}

