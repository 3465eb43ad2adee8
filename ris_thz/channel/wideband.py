"""Wideband OFDM channels: S subcarriers across the bandwidth, every LoS / multi-ray phase and delay,
the spreading loss, the element gains and the molecular absorption evaluated per subcarrier, and a
tapped-delay NLoS component that correlates the subcarriers as a delay spread says.

Representation: the subcarriers are folded into the batch. A wideband :class:`~.container.Channels` of B
channel realisations holds B * S rows, row ``b * S + s`` = subcarrier s of realisation b, and
``meta["subcarriers"] = S``, ``meta["frequencies_hz"]`` (the S subcarrier centres). Every precoder solver and
:func:`ris_thz.system.sum_rate` then work per subcarrier unchanged (OFDM: one precoder per subcarrier); only what
chooses RIS phases must tie them across a realisation's S rows (:func:`ris_thz.system.tie_phases`, the
frequency-flat RIS), and the band's rate is :func:`ris_thz.system.subcarrier_mean` of the rows' rates.

Subcarrier s = 0 .. S - 1 sits at f_s = f_c + (s - (S - 1) / 2) B / S (the centres of S equal sub-bands of the
bandwidth B around the carrier f_c; S = 1 is f_c itself).

Power and noise per subcarrier (flat power spectral density): the BS spreads P_t evenly, P_s = P_t / S, and each
subcarrier sees the thermal noise of its sub-band, sigma_s^2 = N_0 F (B / S) = sigma^2 / S, so the total noise
over the S subcarriers is the narrowband sigma^2 = N_0 F B. The per-subcarrier SINR

    rho_{k,s} = |h_{k,s}^T f_{k,s}|^2 / (sum_{j != k} |h_{k,s}^T f_{j,s}|^2 + sigma_s^2),  tr(F_s F_s^H) = P_t / S,

is invariant to scaling (F_s, sigma_s^2) by the same factor, so it equals the SINR with tr(F_s F_s^H) = P_t
and sigma^2: a wideband Channels keeps ``noise_power`` = sigma^2 (the whole band, as S = 1) and every solver
keeps ``power=P_t``. The rate is R = (1 / S) sum_s sum_k log2(1 + rho_{k,s}) bit/s/Hz and the throughput B R.
A frequency-flat channel therefore gives exactly the narrowband rate for any S.

The NLoS part of a Rician link (eq. sys_11) is a tapped-delay line: L taps at tau_l = l / B, l = 0 .. L - 1,
i.i.d. CN(0, p_l) with an exponential power delay profile p_l ~ exp(-tau_l / sigma_tau) (sum 1),
L = min(S, ceil(5 sigma_tau B) + 1), so that

    H~(f_s) = e^{-j 2 pi (f_s - f_c) d / c} sum_l sqrt(p_l) X_l exp(-j 2 pi (f_s - f_c) tau_l),   E|H~(f_s)|^2 = 1,
    E[H~(f_s) H~(f_s')^*] = sum_l p_l exp(-j 2 pi (f_s - f_s') tau_l)

(tau_l are excess delays after the element pair's LoS delay d / c, so at f_c the draw is the narrowband model's
CN(0, 1) and the LoS and NLoS parts keep their relative phase across the band; :func:`tap_correlation` is the
correlation of the tap sum; Tse & Viswanath, "Fundamentals of Wireless Communication", 2005, Sec. 2.2-2.4;
the exponential profile of Saleh & Valenzuela, IEEE JSAC 1987). sigma_tau = ``scenario.delay_spread_s``; 0 gives
one tap, i.e. the same NLoS draw on every subcarrier (only the geometry varies with f).

Beam squint of a frequency-flat RIS: Dovelos, Assimonis, Ngo, Matthaiou, "Intelligent reflecting surfaces at
terahertz bands: channel modeling and analysis", IEEE ICC Workshops 2021. The per-element path delays that a
true-time-delay RIS compensates are in ``meta["ris_path_delays_s"]`` (:func:`ris_path_delays`).
"""

from __future__ import annotations

import math

import torch

from .absorption import molecular_absorption
from .config import as_scenario_config
from .constants import SPEED_OF_LIGHT
from .container import Channels
from .fading import carrier_phase, link_amplitude, rician_weights
from .geometry import Layout, draw_user_positions, link_geometry, scenario_layout
from .multiray import draw_scatterers, multiray_nlos
from .pathloss import noise_power_w, receiver_loss
from .random import draw_device, real_dtype
from .ris_hardware import hardware_from_scenario

Tensor = torch.Tensor


def subcarrier_frequencies(frequency_hz: float, bandwidth_hz: float, subcarriers: int) -> Tensor:
    """f_s = f_c + (s - (S - 1) / 2) B / S, s = 0 .. S - 1 (Hz): the centres of S equal sub-bands, float64 [S]."""
    S = int(subcarriers)
    if S < 1:
        raise ValueError(f"subcarriers: must be an integer >= 1, got {subcarriers}")
    s = torch.arange(S, dtype=torch.float64)
    return float(frequency_hz) + (s - (S - 1) / 2) * (float(bandwidth_hz) / S)


def tap_profile(delay_spread_s: float, bandwidth_hz: float, subcarriers: int) -> tuple[Tensor, Tensor]:
    """(tau_l [L] s, p_l [L]) of the tapped-delay NLoS (module doc): taps 1 / B apart, exponential profile
    p_l ~ exp(-tau_l / sigma_tau) normalised to sum 1, L = min(S, ceil(5 sigma_tau B) + 1); sigma_tau = 0: one tap."""
    if not (math.isfinite(delay_spread_s) and delay_spread_s >= 0):
        raise ValueError(f"delay_spread_s: must be a finite number >= 0 (s), got {delay_spread_s}")
    S = int(subcarriers)
    taps = 1 if delay_spread_s == 0 else min(S, math.ceil(5 * delay_spread_s * bandwidth_hz) + 1)
    tau = torch.arange(taps, dtype=torch.float64) / float(bandwidth_hz)
    p = torch.ones(1, dtype=torch.float64) if delay_spread_s == 0 else torch.exp(-tau / delay_spread_s)
    return tau, p / p.sum()


def tap_correlation(frequency_offsets_hz: Tensor, tau: Tensor, p: Tensor) -> Tensor:
    """Frequency correlation E[H~(f_s) H~(f_s')^*] = sum_l p_l exp(-j 2 pi (f_s - f_s') tau_l): [S, S] complex128."""
    df = frequency_offsets_hz[:, None] - frequency_offsets_hz[None, :]
    return (p.to(torch.complex128) * torch.exp(-2j * math.pi * df[..., None] * tau)).sum(-1)


def tap_frequency_response(frequency_offsets_hz: Tensor, tau: Tensor, p: Tensor) -> Tensor:
    """[F, L] complex128: sqrt(p_l) exp(-j 2 pi (f - f_c) tau_l), the matrix that maps tap draws to subcarriers."""
    return p.sqrt().to(torch.complex128) * torch.exp(-2j * math.pi * frequency_offsets_hz[:, None] * tau[None, :])


def tapped_nlos(shape: tuple, response: Tensor, generator, device, dtype, unit: bool = True) -> Tensor:
    """Tapped-delay NLoS [B, F, *shape[1:]] complex ``dtype``: L i.i.d. CN(0, 1) draws per entry (shape[0] = B)
    mixed by ``response`` [F, L] (:func:`tap_frequency_response`): unit variance on every subcarrier
    (``unit=False``: the draws' real and imaginary parts N(0, 1), variance 2, for the caller to scale once)."""
    B, rest = shape[0], tuple(shape[1:])
    F, L = response.shape
    real = real_dtype(dtype)
    draws = torch.randn(B, L, *rest, 2, generator=generator, device=draw_device(generator, device), dtype=real)
    draws = draws.to(device)
    draws = torch.view_as_complex(draws * math.sqrt(0.5) if unit else draws).reshape(B, L, -1)
    out = response.to(device=device, dtype=dtype) @ draws  # [B, F, prod(rest)]
    return out.reshape(B, F, *rest)


def ris_path_delays(layout: Layout, num_hops: int) -> list[Tensor]:
    r"""Per-element delay through each RIS, :math:`\tau_{i,n} = (|r_{i,n} - c_{i-1}| + |c_{i+1} - r_{i,n}|) / c`
    minus its mean over the elements (s), c_{i-1} / c_{i+1} the previous / next node centres (BS, RIS, user-cluster
    centre): the delay a true-time-delay element must compensate, I tensors [N_i] float64. At f_c it equals the
    phase a coherent design applies, 2 pi f_c tau_{i,n} mod 2 pi, which fixes the unwrapping of a TTD design."""
    nodes = [layout.bs_position] + [layout.ris_centres[i] for i in range(num_hops)] + [layout.user_centre]
    out = []
    for i in range(num_hops):
        r = layout.ris_elements(i)
        path = (r - nodes[i]).norm(dim=-1) + (nodes[i + 2] - r).norm(dim=-1)
        out.append((path - path.mean()) / SPEED_OF_LIGHT)
    return out


def _fold(x: Tensor) -> Tensor:
    """[B, F, ...] -> [B * F, ...] (row b * F + f)."""
    return x.reshape(x.shape[0] * x.shape[1], *x.shape[2:])


def sample_frequencies(cfg, batch_size: int, frequencies_hz: Tensor, *, generator=None, device=None) -> Channels:
    """B channel realisations of the geometric scenario ``cfg`` evaluated at the F frequencies ``frequencies_hz``
    (one draw of users, fading taps, scatterers and blockage shared by all of them): rows b * F + f.

    The tapped-delay profile (taps, their spacing 1 / B) is that of ``cfg.subcarriers`` and ``cfg.bandwidth_hz``
    whatever frequencies are asked for, so the band and its carrier (:func:`sample_wideband`) share the draws.
    """
    cfg = as_scenario_config(cfg)
    if device is None:
        device = draw_device(generator, torch.device("cpu"))
    device = torch.device(device)
    dtype = {"complex64": torch.complex64, "complex128": torch.complex128}[cfg.dtype]  # = scenario.DTYPES
    freqs = torch.as_tensor(frequencies_hz, dtype=torch.float64).reshape(-1)
    Fn = freqs.shape[0]
    layout = scenario_layout(cfg)
    f_c = float(cfg.frequency_hz)
    a = cfg.absorption
    kappa = molecular_absorption(freqs, model=a.model, temperature_k=a.temperature_k,
                                 relative_humidity=a.relative_humidity, pressure_hpa=a.pressure_hpa,
                                 allow_extrapolation=bool(a.allow_extrapolation))  # [F] 1/m
    lam = SPEED_OF_LIGHT / freqs  # [F]
    spacing_wl = cfg.element_spacing_wl * freqs / f_c  # the element's physical size in wavelengths of f
    tau, p = tap_profile(cfg.delay_spread_s, cfg.bandwidth_hz, cfg.subcarriers)
    offsets = freqs - f_c  # f - f_c [F], Hz
    response = tap_frequency_response(offsets, tau, p)  # [F, L]
    multiray = cfg.small_scale == "multiray"
    num_hops, B, K = int(cfg.num_hops), int(batch_size), int(cfg.users)
    nodes = [(layout.bs_elements(cfg.antennas).to(device), None)]
    for i in range(num_hops):
        nodes.append((layout.ris_elements(i).to(device), layout.ris_normals[i].to(device)))

    def per_f(x: Tensor, ndim: int) -> Tensor:  # [F] -> [F, 1, ..., 1] against a geometry tensor of ndim dims
        return x.to(device).view(Fn, *([1] * ndim))

    def link(tx, rx, rx_normal, k_factor, rows: tuple) -> Tensor:
        """One link at every frequency: [B, F, *rows]; ``rows`` = (R, T) of a node link or (K, 1, T) of users."""
        (tx_pos, tx_normal) = tx
        geom = link_geometry(tx_pos, rx, tx_normal=tx_normal, rx_normal=rx_normal, wavefront=cfg.wavefront)
        nd = geom.phase_distance.ndim
        amp = link_amplitude(geom, frequency_hz=per_f(freqs, nd), kappa_per_m=per_f(kappa, nd),
                             element_model=cfg.element_model, spacing_wl=per_f(spacing_wl, nd),
                             cos_q_exponent=cfg.cos_q_exponent)  # [F, *geom]
        cycles = geom.phase_distance.unsqueeze(0) / per_f(lam, nd)
        phase = carrier_phase(cycles, 1.0, dtype)  # e^{-j 2 pi f d / c} per frequency
        # The NLoS taps' delays are excess delays after the pair's LoS delay d / c: e^{-j 2 pi (f - f_c) d / c}
        # (1 at f_c, where the narrowband model's NLoS has no delay reference).
        excess = carrier_phase(geom.phase_distance.unsqueeze(0) * per_f(offsets / SPEED_OF_LIGHT, nd), 1.0, dtype)
        amp = amp.expand(phase.shape)
        if nd == len(rows) + 1:  # user links carry the batch first: [F, B, ...] -> [B, F, ...]
            amp, phase, excess = amp.movedim(0, 1), phase.movedim(0, 1), excess.movedim(0, 1)
        else:
            amp, phase, excess = amp.unsqueeze(0), phase.unsqueeze(0), excess.unsqueeze(0)
        shape = (B, Fn, *rows)
        amp = amp.to(phase.real.dtype)
        los = amp * phase
        if not multiray:
            # eq. sys_11 per frequency, in the narrowband sampler's order of operations (rician_fading), so that
            # one tap at f_c reproduces it bit for bit
            los_w, nlos_w = rician_weights(k_factor)
            los = (los_w * amp) * phase
            if nlos_w == 0:
                return los.expand(shape).contiguous()
            raw = tapped_nlos((B, *rows), response, generator, device, dtype, unit=False) * excess
            out = torch.view_as_real(raw) * ((nlos_w * math.sqrt(0.5)) * amp[..., None])
            return torch.view_as_complex(out + torch.view_as_real(los.expand(shape)))
        los = los.expand(shape)
        if cfg.num_scatterers == 0:
            return los.contiguous()
        lead = (B,) + rows[:-2]
        scat = draw_scatterers(tx_pos.mean(-2).expand(*lead, 3), rx.mean(-2).expand(*lead, 3),
                               int(cfg.num_scatterers), generator).to(device)
        # One scatterer draw, the rays' phases, spreading, absorption and roughness at each frequency (a loop over
        # the F frequencies, each batched over B).
        nlos = torch.stack([
            multiray_nlos(tx_pos, rx, scat, tx_normal=tx_normal, rx_normal=rx_normal, frequency_hz=float(freqs[j]),
                          wavelength_m=float(lam[j]), kappa_per_m=float(kappa[j]), element_model=cfg.element_model,
                          spacing_wl=float(spacing_wl[j]), cos_q_exponent=cfg.cos_q_exponent,
                          refractive_index=complex(cfg.scatterer_refractive_index, -cfg.scatterer_extinction),
                          roughness_m=cfg.scatterer_roughness_m, dtype=dtype).expand(B, *rows)
            for j in range(Fn)], dim=1)
        return los + nlos

    H = []
    for i in range(num_hops):
        rx_pos, rx_normal = nodes[i + 1]
        H.append(_fold(link(nodes[i], rx_pos, rx_normal, cfg.rician_k_h, (rx_pos.shape[0], nodes[i][0].shape[0]))))
    users = draw_user_positions(cfg, layout, B, generator, device)[:, :, None, :]  # [B, K, 1, 3]
    g = None
    if num_hops:
        n_last = nodes[-1][0].shape[0]
        g = _fold(link(nodes[-1], users, None, cfg.rician_k_g, (K, 1, n_last)).squeeze(-2))
    w = _fold(link(nodes[0], users, None, cfg.rician_k_w, (K, 1, int(cfg.antennas))).squeeze(-2))
    if cfg.direct_blockage_db > 0:
        w = w * 10.0 ** (-cfg.direct_blockage_db / 20.0)
    if cfg.extra_loss_db > 0:  # receiver-side loss, once on every path into a user (RIS chain and direct link)
        g, w = receiver_loss(g, cfg.extra_loss_db), receiver_loss(w, cfg.extra_loss_db)
    if cfg.blockage_probability > 0:  # a blocked user is blocked on every subcarrier
        blocked = torch.rand(B, K, 1, generator=generator, device=draw_device(generator, device))
        blocked = (blocked < cfg.blockage_probability).to(device).repeat_interleave(Fn, 0)
        w = w.masked_fill(blocked, 0)
    meta = {
        "scenario": cfg.name,
        "kind": "geometric",
        "wavelength_m": layout.wavelength_m,
        "kappa_per_m": [float(k) for k in kappa],
        "bs_position": layout.bs_position,
        "ris_centres": layout.ris_centres,
        "user_centre": layout.user_centre,
        "user_positions_m": users[:, :, 0, :],  # [B, K, 3]: each realisation's users (at every frequency)
        "subcarriers": Fn,
        "frequencies_hz": [float(f) for f in freqs],
        "carrier_hz": f_c,
        "ris_path_delays_s": ris_path_delays(layout, num_hops),
    }
    noise = noise_power_w(cfg.bandwidth_hz, cfg.noise_psd_dbm_hz, cfg.noise_figure_db)  # the whole band (module doc)
    return Channels(H=H, g=g, w=w, noise_power=noise, meta=meta)


def sample_wideband(cfg, batch_size: int, *, generator=None, device=None) -> tuple[Channels, Channels]:
    """(band, carrier): the S subcarriers of ``cfg`` (rows b * S + s, ``meta["subcarriers"] = S``) and, from the
    same draws, the channel at f_c alone (B rows: what a narrowband design at the carrier sees, ``design=center``)."""
    cfg = as_scenario_config(cfg)
    S = int(cfg.subcarriers)
    freqs = torch.cat([subcarrier_frequencies(cfg.frequency_hz, cfg.bandwidth_hz, S),
                       torch.tensor([float(cfg.frequency_hz)], dtype=torch.float64)])
    both = sample_frequencies(cfg, batch_size, freqs, generator=generator, device=device)
    B = int(batch_size)
    band_rows = (torch.arange(B)[:, None] * (S + 1) + torch.arange(S)[None, :]).reshape(-1).to(both.device)
    centre_rows = torch.arange(B, device=both.device) * (S + 1) + S
    meta = dict(both.meta)
    band = Channels([h[band_rows] for h in both.H], both.g[band_rows], both.w[band_rows], both.noise_power,
                    dict(meta, subcarriers=S, frequencies_hz=meta["frequencies_hz"][:S],
                         kappa_per_m=meta["kappa_per_m"][:S]))
    centre = Channels([h[centre_rows] for h in both.H], both.g[centre_rows], both.w[centre_rows], both.noise_power,
                      dict(meta, subcarriers=1, frequencies_hz=meta["frequencies_hz"][S:],
                           kappa_per_m=meta["kappa_per_m"][S:]))
    band.ris_hardware = centre.ris_hardware = hardware_from_scenario(cfg)  # the RIS elements of both
    return band, centre


def sample_wideband_channels(cfg, batch_size: int, *, generator=None, device=None) -> Channels:
    """The S subcarriers of ``cfg`` (``sample_channels`` with ``subcarriers`` > 1): B * S rows, b * S + s."""
    cfg = as_scenario_config(cfg)
    freqs = subcarrier_frequencies(cfg.frequency_hz, cfg.bandwidth_hz, cfg.subcarriers)
    return sample_frequencies(cfg, batch_size, freqs, generator=generator, device=device)


def subcarriers_of(channels: Channels) -> int:
    """S of a (possibly wideband) Channels: ``meta["subcarriers"]``, 1 when absent (narrowband)."""
    return int(channels.meta.get("subcarriers", 1))


def realisations_of(channels: Channels) -> int:
    """B, the channel realisations of a (possibly wideband: B S rows) Channels."""
    return channels.batch_size // subcarriers_of(channels)
