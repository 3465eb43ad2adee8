"""Wideband (OFDM) evaluation: the schemes that have a meaning with a frequency-flat RIS, scored by
the band rate R = (1 / S) sum_s C_s (bit/s/Hz, :func:`ris_thz.beamforming.wideband.band_rate`), on one seeded
wideband held-out set.

Channels: :func:`ris_thz.channel.wideband.sample_wideband` (the S subcarrier rows b S + s, and the same draws at
the carrier f_c for the narrowband design); a rate of channel b is its band rate, throughput = bandwidth x R.

Schemes (:data:`WIDEBAND_SCHEMES`; every phase profile is realised by the RIS hardware, ``Channels.ris_hardware``):

* ``zf_wf`` -- theta = 1 (frequency-flat by construction), ZF water-filling per subcarrier;
* ``wb_center`` -- AO at f_c, its phases on every subcarrier (the narrowband design), WMMSE per subcarrier;
* ``wb_wideband`` -- the wideband AO on the band rate (:func:`ris_thz.beamforming.wideband.wideband_ao`);
* ``wb_ttd`` -- the centre design realised by true-time-delay elements (the squint-free bound of that design);
* ``random`` -- random search: the best of ``tries`` uniform phase profiles per channel, each tied over the band
  and precoded per subcarrier with ``precoder`` (:func:`wideband_random_search`);
* the trained policy (``policy`` / ``ddpg`` in the evaluate app): its action in the wideband env, whose reward
  is the band rate.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch

from ..beamforming.wideband import SCHEME_DESIGNS, WIDEBAND_SCHEMES, ttd_rows
from ..channel import Channels, make_generator
from ..channel.config import as_scenario_config
from ..channel.wideband import subcarriers_of
from ..system import cascaded_channel, feasible_phases, phases_from_angles, subcarrier_mean, sum_rate
from .heldout import wideband_heldout
from .schemes import scheme_rows

Tensor = torch.Tensor


def is_wideband(channels_or_scenario) -> bool:
    """Whether a Channels (``meta["subcarriers"]``) or a scenario (``subcarriers``) has S > 1."""
    if isinstance(channels_or_scenario, Channels):
        return subcarriers_of(channels_or_scenario) > 1
    return int(as_scenario_config(channels_or_scenario).subcarriers) > 1


def wideband_random_search(band: Channels, tries: int, *, power: float, seed: int, precoder: str = "auto",
                           chunk: int = 16, ris_ttd: bool = False) -> tuple[Tensor, float]:
    """(best band rate [B] over ``tries`` uniform phase profiles per channel, ms per channel).

    Each draw phi ~ U[0, 2 pi)^N_i is realised by the RIS hardware (:func:`ris_thz.system.feasible_phases`),
    tied over the S subcarriers (``ris_ttd``: realised by true-time-delay elements,
    :func:`ris_thz.beamforming.wideband.ttd_rows`) and precoded per subcarrier row by ``precoder`` (``auto``:
    zf_wf for K <= M, else rzf; any env ``phases_precoder``); its score is the band rate (1 / S) sum_s C_s."""
    from ..beamforming.linear import closed_form_name
    from ..envs.solvers import precoder_for_phases

    if int(tries) < 1:
        raise ValueError(f"tries: must be >= 1, got {tries}")
    S = subcarriers_of(band)
    B = band.batch_size // S
    name = closed_form_name(band.num_users, band.num_antennas) if precoder == "auto" else precoder
    gen = make_generator(int(seed), band.device)
    real = band.w.real.dtype
    t0 = time.perf_counter()
    best = torch.full((B,), float("-inf"), dtype=torch.float64, device=band.device)
    noise = band.noise_tensor()
    for start in range(0, int(tries), int(chunk)):
        n = min(int(chunk), int(tries) - start)

        def rows(x: Tensor) -> Tensor:  # [B S, ...] -> [B n S, ...], row (b n + j) S + s
            x = x.reshape(B, 1, S, *x.shape[1:]).expand(B, n, S, *x.shape[1:])
            return x.reshape(B * n * S, *x.shape[3:])

        theta = [feasible_phases(phases_from_angles(2 * torch.pi * torch.rand(B * n, N, generator=gen,
                                                                               device=band.device, dtype=real)),
                                 band.ris_hardware).to(band.dtype) for N in band.ris_elements]
        # rows (b n + j) S + s: ris_thz.system.tie_phases (a flat RIS) or the TTD elements' per-subcarrier phases
        tied = ttd_rows(theta, band.meta) if ris_ttd else [t.repeat_interleave(S, 0) for t in theta]
        h = cascaded_channel([rows(H) for H in band.H], rows(band.g), rows(band.w), tied)
        nz = rows(noise)
        F = precoder_for_phases(name, h, power, nz)
        rate = subcarrier_mean(sum_rate(h, F, nz), S).view(B, n).max(-1).values.double()
        best = torch.maximum(best, rate)
    return best.cpu(), 1e3 * (time.perf_counter() - t0) / B


def run_wideband_schemes(band: Channels, centre: Channels, schemes: Sequence[str], *, power: float,
                         bandwidth_hz: float, seed: int = 0, distance_m: float | None = None,
                         solver_options: dict | None = None, skipped: dict | None = None,
                         ris_ttd: bool = False) -> list[dict]:
    """One results.csv row per scheme x channel (``sum_rate`` = band rate) for :data:`WIDEBAND_SCHEMES`.
    ``solver_options``: ``ao`` (the centre AO of the designs: restarts, max_iters, ...), ``wb_wideband``
    (``wideband_iters``, ``wmmse_iters``, ``extra_starts``), ``random`` (``tries``, default 200, ``precoder``)."""
    from ..beamforming import solve
    from ..beamforming.wideband import solve_wideband

    options = dict(solver_options or {})
    ao_options = dict(options.get("ao", {}) or {})
    S = subcarriers_of(band)
    rows: list[dict] = []
    centre_bf, centre_ms = None, 0.0
    for scheme in schemes:
        if scheme not in WIDEBAND_SCHEMES:
            raise ValueError(f"schemes: {scheme!r} has no wideband meaning (subcarriers={S}); wideband schemes: "
                             f"{list(WIDEBAND_SCHEMES)} and the trained policy")
        t0 = time.perf_counter()
        extra = 0.0
        if scheme == "zf_wf":
            bf = solve("zf_wf", band, power=power, generator=make_generator(seed, band.device), phase_init="ones")
            rate = subcarrier_mean(bf.sum_rate, S)  # theta = 1 on every row: frequency-flat as it stands
        elif scheme == "random":
            opts = dict(options.get("random", {}) or {})
            rate, _ = wideband_random_search(band, int(opts.get("tries", 200)), power=power, seed=seed + 1,
                                             precoder=str(opts.get("precoder", "auto")), ris_ttd=ris_ttd)
        else:
            if centre_bf is None:  # the centre AO, shared by the designs (as fig_wideband)
                t1 = time.perf_counter()
                centre_bf = solve("ao", centre, power=power, seed=seed, **ao_options)
                centre_ms = (time.perf_counter() - t1) * 1e3
                t0 = time.perf_counter()
            extra = centre_ms
            opts = dict(options.get(scheme, {}) or {})
            starts = tuple(int(x) for x in opts.pop("extra_starts", ()))
            rate = solve_wideband(band, centre, power=power, seed=seed, centre_bf=centre_bf, ao_options=ao_options,
                                  **({"extra_starts": starts} if scheme == "wb_wideband" else {}),
                                  **opts, **SCHEME_DESIGNS[scheme])["rate"]
        ms = ((time.perf_counter() - t0) * 1e3 + extra) / centre.batch_size
        rate = rate.detach().double().cpu()
        if not bool(torch.isfinite(rate).all()):
            raise ValueError(f"{scheme}: non-finite band rate (a numerical breakdown of the solver)")
        rows += scheme_rows(scheme, rate, bandwidth_hz=bandwidth_hz, solve_time_ms=ms, distance_m=distance_m)
    return rows


def wideband_policy_summary(*, label: str, mode: str, band: Channels, centre: Channels, seed: int, power: float,
                            bandwidth_hz: float, schemes: Sequence[str], policy_rate: Tensor, policy_ms: float,
                            single_rate: Tensor, tries: int, refine_steps: int, precoder: str = "auto",
                            ris_ttd: bool = False) -> dict:
    """:func:`ris_thz.evaluation.summary.policy_summary` for a wideband held-out set: the learner's band rate
    beside ``schemes`` (:data:`WIDEBAND_SCHEMES`) and random search with ``tries`` (and 1) profiles, every rate
    the band mean over the S subcarriers; ``wideband`` names S and the rate definition."""
    from .summary import learner_comparison, ratios, scheme_table, theta_one_entry

    S = subcarriers_of(band)
    skipped = {s: f"no wideband meaning (subcarriers={S}); wideband schemes: {list(WIDEBAND_SCHEMES)}"
               for s in schemes if s not in WIDEBAND_SCHEMES}
    classical_names = [s for s in schemes if s != "random" and s not in skipped]
    rows = run_wideband_schemes(band, centre, classical_names, power=power, bandwidth_hz=bandwidth_hz, seed=seed)
    if tries > 0:
        rs, ms_rs = wideband_random_search(band, tries, power=power, seed=seed + 1, precoder=precoder,
                                           ris_ttd=ris_ttd)
        rows += scheme_rows(f"random_search_{tries}", rs, bandwidth_hz=bandwidth_hz, solve_time_ms=ms_rs)
    rows += scheme_rows(label, policy_rate, bandwidth_hz=bandwidth_hz, solve_time_ms=policy_ms)
    table = scheme_table(rows)
    out: dict = {"mode": mode, "label": label, "eval_channels": centre.batch_size, "eval_seed": seed,
                 "eval_refine_steps": int(refine_steps), "schemes": table, "skipped_schemes": skipped,
                 "wideband": {"subcarriers": S, "rate": "band mean (1/S) sum_s C_s in bit/s/Hz over S OFDM "
                              "subcarriers, frequency-flat RIS; throughput = bandwidth x band mean",
                              "ris_ttd": bool(ris_ttd)}}  # true: the learner's RIS (and random search) are TTD
    classical, comparison = learner_comparison(table, label)
    out.update(comparison)
    rs1, _ = wideband_random_search(band, 1, power=power, seed=seed + 2, precoder=precoder, ris_ttd=ris_ttd)
    entry = {"mean_sum_rate": float(single_rate.double().mean()), "random_phases_mean_sum_rate": float(rs1.mean())}
    if classical:
        entry["ratio_to"] = ratios(entry["mean_sum_rate"], classical)
    out["policy_single_action"] = entry
    if "zf_wf" in table and table["zf_wf"]["mean_sum_rate"] > 0:
        out["theta_one"] = theta_one_entry(table, reference="zf_wf (theta=1)", rate=table["zf_wf"]["mean_sum_rate"],
                                           label=label, single=entry["mean_sum_rate"])
    return out

