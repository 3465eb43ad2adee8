"""Wideband (OFDM) beamforming with a frequency-flat RIS.

The channels are a wideband :class:`~ris_thz.channel.Channels` (:mod:`ris_thz.channel.wideband`): B realisations
x S subcarriers folded into the batch, row b * S + s. The RIS phases are shared by a realisation's S rows
(:func:`ris_thz.system.tie_phases`), the digital precoder is per subcarrier (``precoder="ofdm"``) or one F for
the whole band (``"shared"``), and the objective is the band rate R = (1 / S) sum_s C_s (bit/s/Hz).

Designs (:func:`solve_wideband`):

* ``design="center"``: AO (:mod:`.ao`) on the channel at the carrier f_c, its phases applied on every subcarrier:
  what a narrowband design delivers over the band (beam squint).
* ``design="wideband"``: :func:`wideband_ao` from the centre design: WMMSE blocks per subcarrier, and the phase
  block on the sum over the S subcarriers of the per-subcarrier WMMSE quadratics (Shi et al., IEEE TSP 2011; Guo
  et al., IEEE TWC 2020, summed over subcarriers as in Yang et al., "Intelligent reflecting surface meets OFDM:
  protocol design and rate maximization", IEEE TCOM 2020), minimised exactly element by element. Every block is
  an exact minimiser of the summed WMMSE objective, so the band rate never decreases.
* ``ris_ttd=True``: each element a true time delay tau_n (its phase exp(j 2 pi f tau_n) scales with f): the
  centre design's phases unwrapped around the geometric delays of ``meta["ris_path_delays_s"]``
  (:func:`unwrap_to_delays`) and scaled to every subcarrier (:func:`ris_thz.system.true_time_delay_phases`):
  the squint-free bound of the centre design.

RIS hardware (``Channels.ris_hardware``: b-bit phases, practical amplitude): every design's profile is
scored as the RIS realises it, :func:`ris_thz.system.feasible_phases` of each subcarrier row's phases
(:func:`band_phases`; a tied profile is quantised once, a TTD profile per subcarrier). The centre AO designs for
that hardware itself (``solve("ao")`` on ``centre``, which carries it); the wideband AO's phase block is the
continuous element step, its result quantised for scoring.
"""

from __future__ import annotations

import math

import torch

from ..channel.container import Channels
from ..channel.random import make_generator
from ..channel.wideband import subcarriers_of
from ..system import (
    cascaded_channel,
    feasible_phases,
    hop_factors,
    normalize_power,
    subcarrier_mean,
    sum_rate,
    tie_phases,
    true_time_delay_phases,
)
from .base import Problem, normalise, solve
from .linear import closed_form_precoder, rzf
from .phases import element_sweep, wmmse_phase_quadratic
from .wmmse import mmse_receivers_and_weights, wmmse, wmmse_precoder_step

Tensor = torch.Tensor
DESIGNS = ("center", "wideband", "per_subcarrier")
PRECODERS = ("ofdm", "shared")
# The evaluation's wideband scheme names (ris_thz.evaluation.wideband, the evaluate app, train's eval_schemes): the
# designs below by name, beside zf_wf (theta = 1, frequency-flat as it stands) and random search over flat profiles.
SCHEME_DESIGNS = {"wb_center": dict(design="center"), "wb_wideband": dict(design="wideband"),
                  "wb_ttd": dict(design="center", ris_ttd=True)}
WIDEBAND_SCHEMES = ("zf_wf", *SCHEME_DESIGNS, "random")


def _blocks(h: Tensor, F: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """(u, omega, sum rate [rows]) of the normalised problem at (h, F); omega = 1 + SINR."""
    u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
    return u, omega, torch.log2(omega).sum(-1)


def shared_wmmse_precoder_step(h: Tensor, u: Tensor, omega: Tensor, subcarriers: int) -> Tensor:
    """One F [B, M, K] for all S subcarriers, the exact minimiser of the WMMSE objective summed over them
    (unit power and noise, sum-power form of :mod:`.wmmse`):

        f_k = (sum_s Q_s + (sum_s sum_l c_ls) I)^{-1} sum_s omega_ks u_ks conj(h_ks),
        Q_s = sum_l c_ls conj(h_ls) h_ls^T,  c_ls = omega_ls |u_ls|^2,

    then tr(F F^H) = 1. h [B * S, K, M] (row b * S + s), u, omega [B * S, K]."""
    S = int(subcarriers)
    rows, K, M = h.shape
    A = h.mH  # [B * S, M, K], column k is conj(h_k)
    c = omega * u.abs().square()
    Q = ((A * c.unsqueeze(-2).to(A.dtype)) @ A.mH).view(-1, S, M, M).sum(1)
    reg = c.sum(-1).view(-1, S).sum(1)
    rhs = (A * (omega.to(A.dtype) * u).unsqueeze(-2)).view(-1, S, M, K).sum(1)
    eye = torch.eye(M, dtype=A.dtype, device=A.device)
    F = torch.linalg.solve(Q + reg.view(-1, 1, 1).to(A.dtype) * eye, rhs)
    return normalize_power(F, 1.0)


def shared_wmmse(h: Tensor, subcarriers: int, iters: int = 50) -> Tensor:
    """The shared-precoder WMMSE (``precoder=shared``) on normalised rows h [B * S, K, M]: RZF on the subcarrier-mean
    channel, then ``iters`` :func:`shared_wmmse_precoder_step` (monotone in the band rate). Returns F [B, M, K]."""
    S = int(subcarriers)
    F = rzf(subcarrier_mean(h, S), 1.0, 1.0)
    for _ in range(int(iters)):
        u, omega, _ = _blocks(h, tie_phases(F, S))
        F = shared_wmmse_precoder_step(h, u, omega, S)
    return F


def band_precoders(h: Tensor, subcarriers: int, precoder: str = "ofdm", iters: int = 100,
                   F0: Tensor | None = None) -> Tensor:
    """Precoders [B * S, M, K] for normalised rows h: per-subcarrier WMMSE (``ofdm``, Shi 2011, from ZF-WF / RZF
    and, if given, also from ``F0`` [B * S, M, K], the better of the two per row) or one shared F tiled over the
    rows (``shared``)."""
    if precoder not in PRECODERS:
        raise ValueError(f"precoder: expected one of {list(PRECODERS)}, got {precoder!r}")
    if precoder == "ofdm":
        F = wmmse(h, 1.0, 1.0, max_iters=int(iters), tol=1e-7)[0]
        if F0 is None:
            return F
        F_alt = wmmse(h, 1.0, 1.0, F0=F0, max_iters=int(iters), tol=1e-7)[0]
        better = sum_rate(h, F_alt, 1.0) > sum_rate(h, F, 1.0)
        return torch.where(better.view(-1, 1, 1), F_alt, F)
    return tie_phases(shared_wmmse(h, subcarriers, iters), subcarriers)


def wideband_ao(
    problem: Problem,
    subcarriers: int,
    phases: list[Tensor],
    *,
    precoder: str = "ofdm",
    max_iters: int = 30,
    tol: float = 1e-4,
    sweeps: int = 1,
    guard: bool = True,
) -> dict:
    """AO on the band rate with frequency-flat phases (module doc).

    Args:
        problem: normalised wideband rows (:func:`~.base.normalise` of a wideband Channels), B * S rows.
        subcarriers: S.
        phases: I tensors [B, N_i], the start (e.g. the centre design).
        precoder: ``ofdm`` (F per subcarrier) or ``shared`` (one F).
        guard: reject a phase update that lowers a channel's band rate (floating-point round-off only).

    Returns:
        dict with ``phases`` (I x [B, N_i]), ``F`` [B * S, M, K] (unit power), ``rate`` [B] band rate of the
        normalised problem and ``history`` [T, B].
    """
    if precoder not in PRECODERS:
        raise ValueError(f"precoder: expected one of {list(PRECODERS)}, got {precoder!r}")
    S = int(subcarriers)
    theta = [t.clone() for t in phases]
    B = theta[0].shape[0] if theta else problem.batch_size // S
    w = problem.w
    h = problem.h_eff([tie_phases(t, S) for t in theta])
    F = closed_form_precoder(h, 1.0, 1.0) if precoder == "ofdm" else tie_phases(shared_wmmse(h, S, 1), S)
    u, omega, rows = _blocks(h, F)
    rate = subcarrier_mean(rows, S)
    history = [rate]
    for _ in range(int(max_iters)):
        start = rate
        F = (wmmse_precoder_step(h, u, omega, 1.0, 1.0) if precoder == "ofdm"
             else tie_phases(shared_wmmse_precoder_step(h, u, omega, S), S))
        u, omega, rows = _blocks(h, F)
        rate = subcarrier_mean(rows, S)
        for i in range(problem.num_hops):
            R, L = hop_factors(problem.H, problem.g, [tie_phases(t, S) for t in theta], i)
            A, b = wmmse_phase_quadratic(R, L, w, F, u, omega)
            N = A.shape[-1]
            A, b = A.view(B, S, N, N).sum(1), b.view(B, S, N).sum(1)  # the quadratic summed over subcarriers
            new = element_sweep(theta[i], A, b, sweeps)
            h_new = (L * tie_phases(new, S).unsqueeze(-2)) @ R + w
            u_new, omega_new, rows_new = _blocks(h_new, F)
            rate_new = subcarrier_mean(rows_new, S)
            ok = rate_new >= rate if guard else torch.ones_like(rate, dtype=torch.bool)
            ok_rows = tie_phases(ok.unsqueeze(-1), S).squeeze(-1)
            theta[i] = torch.where(ok.unsqueeze(-1), new, theta[i])
            h = torch.where(ok_rows.view(-1, 1, 1), h_new, h)
            u = torch.where(ok_rows.unsqueeze(-1), u_new, u)
            omega = torch.where(ok_rows.unsqueeze(-1), omega_new, omega)
            rate = torch.where(ok, rate_new, rate)
        history.append(rate)
        if bool(((rate - start) <= tol * start.abs().clamp_min(1.0)).all()):
            break
    return {"phases": theta, "F": F, "rate": rate, "history": torch.stack(history)}


def unwrap_to_delays(theta: Tensor, path_delays_s: Tensor, carrier_hz: float) -> Tensor:
    r"""Unwrapped phases phi [B, N] (rad at f_c) of a true-time-delay RIS that realises ``theta`` at f_c:

    phi_n = psi_n + 2 pi round((2 pi f_c tau_n + c_0 - psi_n) / (2 pi)),  psi_n = arg theta_n,
    c_0 = arg sum_n theta_n e^{-j 2 pi f_c tau_n}

    (tau_n = ``path_delays_s`` the geometric delay through element n, c_0 the design's common phase): the delay
    phi_n / (2 pi f_c) of every element is the one nearest its geometric path delay, so a coherent centre design
    stays coherent at every f (exp(j phi_n f / f_c) compensates exp(-j 2 pi f tau_n))."""
    ref = (2 * math.pi * carrier_hz) * path_delays_s.to(theta.device, torch.float64)  # [N]
    psi = torch.angle(theta).to(torch.float64)
    c0 = torch.angle((theta.to(torch.complex128) * torch.exp(-1j * ref)).sum(-1, keepdim=True))
    target = ref + c0
    return (psi + 2 * math.pi * torch.round((target - psi) / (2 * math.pi))).to(theta.real.dtype)


def band_phases(theta: list[Tensor], channels: Channels, ris_ttd: bool = False) -> list[Tensor]:
    """Phases per row [B * S, N_i] of a wideband Channels: ``theta`` (I x [B, N_i]) tied over the subcarriers,
    or (``ris_ttd``) realised by true time delays (:func:`unwrap_to_delays`, then
    :func:`ris_thz.system.true_time_delay_phases`); with non-ideal ``channels.ris_hardware`` the realised
    coefficients (:func:`ris_thz.system.feasible_phases`; ideal: unchanged, bit for bit)."""
    S = subcarriers_of(channels)
    hw = channels.ris_hardware
    if not ris_ttd:
        return [tie_phases(feasible_phases(t, hw) if not hw.is_ideal else t, S) for t in theta]
    rows = ttd_rows(theta, channels.meta)
    return rows if hw.is_ideal else [feasible_phases(r, hw) for r in rows]


def ttd_rows(theta: list[Tensor], meta: dict) -> list[Tensor]:
    """Per-row phases [B * S, N_i] of true-time-delay elements realising ``theta`` (I x [B, N_i]) at f_c: unwrapped
    to the geometric path delays (:func:`unwrap_to_delays`), scaled by f_s / f_c on every subcarrier
    (:func:`ris_thz.system.true_time_delay_phases`); ``meta``: a geometric wideband Channels' (carrier_hz,
    frequencies_hz, ris_path_delays_s)."""
    if "ris_path_delays_s" not in meta:
        raise ValueError("ris_ttd: needs geometric wideband channels (meta['ris_path_delays_s']; kind=geometric)")
    f_c = float(meta["carrier_hz"])
    ratio = torch.tensor(meta["frequencies_hz"], dtype=torch.float64) / f_c
    return [true_time_delay_phases(unwrap_to_delays(t, tau, f_c), ratio).to(t.dtype)
            for t, tau in zip(theta, meta["ris_path_delays_s"])]


def band_rate(channels: Channels, phases_rows: list[Tensor], F_rows: Tensor) -> tuple[Tensor, Tensor]:
    """(band rate [B], per-subcarrier sum rate [B, S]) in bit/s/Hz of (F_rows, phases_rows) on the original
    wideband channels (eq. sys_6 per subcarrier, then the mean; throughput = bandwidth x band rate)."""
    S = subcarriers_of(channels)
    h = cascaded_channel(channels.H, channels.g, channels.w, phases_rows)
    rows = sum_rate(h, F_rows, channels.noise_tensor())
    return subcarrier_mean(rows, S), rows.view(-1, S)


def solve_wideband(
    band: Channels,
    centre: Channels,
    *,
    power: float,
    design: str = "wideband",
    precoder: str = "ofdm",
    ris_ttd: bool = False,
    seed: int = 0,
    ao_options: dict | None = None,
    wideband_iters: int = 30,
    wmmse_iters: int = 100,
    centre_bf=None,
    extra_starts: tuple = (),
) -> dict:
    """Phases and precoders for a wideband channel set, scored over the band.

    Args:
        band: wideband Channels (B * S rows); centre: the same draws at f_c (B rows), from
            :func:`ris_thz.channel.wideband.sample_wideband`.
        power: P_t in W (per subcarrier P_t / S against sigma^2 / S: the same SINRs, see the channel module).
        design: ``center`` (AO at f_c) or ``wideband`` (:func:`wideband_ao` from the centre design).
        precoder: ``ofdm`` (WMMSE per subcarrier) or ``shared`` (one F: the centre AO's for ``center``, the shared
            WMMSE for ``wideband``).
        ris_ttd: true-time-delay elements (only with ``design=center``: the squint-free bound of that design).
        centre_bf: a :class:`~.base.Beamformer` of ``solve("ao", centre, ...)`` already computed (several designs
            of one channel set share it).
        extra_starts: ``design=wideband`` only: subcarrier indices s whose narrowband AO design also starts the
            wideband AO (the best of all starts per channel is kept; the AO is local, e.g. (S // 4, 3 * S // 4)).

    Returns:
        dict: ``rate`` [B] band rate (bit/s/Hz), ``per_subcarrier`` [B, S], ``phases`` (I x [B, N_i] at f_c),
        ``phases_rows`` (I x [B * S, N_i]), ``F`` [B * S, M, K] (tr = P_t per row).
    """
    if design not in DESIGNS:
        raise ValueError(f"design: expected one of {list(DESIGNS)}, got {design!r}")
    if precoder not in PRECODERS:
        raise ValueError(f"precoder: expected one of {list(PRECODERS)}, got {precoder!r}")
    if ris_ttd and design != "center":
        raise ValueError("ris_ttd: true-time-delay phases are defined for design=center (the squint-free bound), "
                         f"got design={design!r}")
    S = subcarriers_of(band)
    if design == "per_subcarrier":  # a frequency-selective RIS: narrowband AO on every subcarrier row
        bf = solve("ao", band, power=power, seed=seed, **(ao_options or {}))
        return {"rate": subcarrier_mean(bf.sum_rate, S), "per_subcarrier": bf.sum_rate.view(-1, S),
                "phases": None, "phases_rows": bf.phases, "F": bf.F}
    gen = make_generator(seed, band.device)
    if centre_bf is None:
        centre_bf = solve("ao", centre, power=power, seed=seed, **(ao_options or {}))
    theta = centre_bf.phases
    problem, sqrt_p = normalise(band, power, None, gen)
    to_unit = tie_phases((1.0 / centre_bf.F.abs().square().sum((-2, -1)).sqrt()).view(-1, 1, 1), S)
    F_centre = tie_phases(centre_bf.F, S) * to_unit.to(band.dtype)  # the carrier's AO precoder, unit power
    F_start = F_centre
    starts = []  # (phases, F0) of the wideband AO runs
    if design == "wideband":
        out = wideband_ao(problem, S, theta, precoder=precoder, max_iters=wideband_iters)
        theta, F_start = out["phases"], out["F"]
        for s_idx in extra_starts:
            if not 0 <= int(s_idx) < S:
                raise ValueError(f"extra_starts: subcarrier indices must be in [0, {S - 1}], got {s_idx}")
            rows_s = torch.arange(centre.batch_size, device=band.device) * S + int(s_idx)
            sub = Channels([h[rows_s] for h in band.H], band.g[rows_s], band.w[rows_s], band.noise_power)
            start = solve("ao", sub, power=power, seed=seed, **(ao_options or {})).phases
            more = wideband_ao(problem, S, start, precoder=precoder, max_iters=wideband_iters)
            starts.append((more["phases"], more["F"]))

    def score(theta, F0):
        rows = band_phases(theta, band, ris_ttd)
        if design == "center" and precoder == "shared":
            F = tie_phases(centre_bf.F, S)  # the narrowband precoder on every subcarrier
        else:  # WMMSE per subcarrier (from ZF-WF and from F0) or the shared WMMSE
            F = band_precoders(problem.h_eff(rows), S, precoder, wmmse_iters, F0 if precoder == "ofdm" else None)
            F = F * sqrt_p.view(-1, 1, 1).to(band.dtype)
        return (*band_rate(band, rows, F), rows, F)

    rate, per_sub, rows, F = score(theta, F_start)
    if design == "wideband":  # the best start per channel, never below the centre design (as AO and theta = 1)
        for cand_theta, cand_F0 in [(centre_bf.phases, F_centre)] + starts:
            c_rate, c_sub, _, c_F = score(cand_theta, cand_F0)
            better = c_rate > rate
            rate, per_sub = torch.where(better, c_rate, rate), torch.where(better.unsqueeze(-1), c_sub, per_sub)
            theta = [torch.where(better.unsqueeze(-1), a, b) for a, b in zip(cand_theta, theta)]
            F = torch.where(tie_phases(better.view(-1, 1, 1), S), c_F, F)
        rows = band_phases(theta, band, ris_ttd)
    return {"rate": rate, "per_subcarrier": per_sub, "phases": theta, "phases_rows": rows, "F": F}
