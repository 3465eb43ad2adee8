"""Signal model of the multi-hop RIS system (paper Section II.B-C).

Every function is batched over a leading dimension ``B``, works on any device and is differentiable
(autograd flows through the phases ``theta`` and the precoder ``F``). Shapes:

========  =====================  ====================================================
symbol    tensor                 shape
========  =====================  ====================================================
H_1       ``H[0]``               [B, N_1, M]      BS -> RIS 1
H_i       ``H[i-1]``             [B, N_i, N_{i-1}] RIS i-1 -> RIS i
g_k       ``g``                  [B, K, N_I]      last RIS -> user k (row k is g_k^T)
w_k       ``w``                  [B, K, M]        direct BS -> user k
theta_i   ``phases[i-1]``        [B, N_i]         diagonal of Phi_i, |theta| = 1 (what a RIS realises:
                                                  :func:`feasible_phases`; b-bit / practical amplitude)
F         ``F``                  [B, M, K]        digital precoder, column k is f_k
h_k       ``cascaded_channel``   [B, K, M]        composite channel (row k is h_k^T)
========  =====================  ====================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from .channel.random import real_dtype

Tensor = torch.Tensor


def cascaded_channel(H: Sequence[Tensor], g: Tensor, w: Tensor, phases: Sequence[Tensor]) -> Tensor:
    """Composite channel h_k^T = g_k^T Phi_I H_I ... Phi_1 H_1 + w_k (eq. sys_1), all users at once.

    Args:
        H: I tensors; ``H[0]`` [B, N_1, M], ``H[i]`` [B, N_{i+1}, N_i].
        g: [B, K, N_I] last-RIS -> user channels (ignored when I = 0).
        w: [B, K, M] direct channels.
        phases: I complex tensors [B, N_i] (the diagonals of Phi_i).

    Returns:
        [B, K, M] complex. With I = 0 (no RIS) this is ``w``.
    """
    if len(H) != len(phases):
        raise ValueError(f"phases: expected one tensor per hop ({len(H)}), got {len(phases)}")
    if len(H) == 0:
        return w
    K, M = w.shape[-2], w.shape[-1]
    if K <= M:
        # From the user side, x <- (x * theta_i) @ H_i: sum_i K N_i N_{i-1} multiply-adds.
        x = g
        for H_i, theta_i in zip(reversed(H), reversed(phases)):
            x = (x * theta_i.unsqueeze(-2)) @ H_i
        return x + w
    # From the BS side, R <- theta_i * (H_i @ R): sum_i N_i N_{i-1} M + K N_I M, cheaper when K > M.
    R = phases[0].unsqueeze(-1) * H[0]
    for H_i, theta_i in zip(H[1:], phases[1:]):
        R = theta_i.unsqueeze(-1) * (H_i @ R)
    return g @ R + w


def network_channel(links, w: Tensor, phases: Sequence[Tensor], max_bounces: int | None = None) -> Tensor:
    r"""Composite channel of a RIS network (eq. sys_1 summed over the RIS graph), all users at once:

    .. math:: h_k^T = w_k^T + \sum_{L=1}^{L_{max}} \sum_{r_1 \to \dots \to r_L}
              g_{k, r_L}^T \Phi_{r_L} S_{r_L r_{L-1}} \cdots \Phi_{r_2} S_{r_2 r_1} \Phi_{r_1} T_{r_1}

    over every walk of L reflections whose consecutive RISs see each other (:mod:`ris_thz.channel.network`),
    each RIS reflecting whatever reaches it with its one phase vector; T_r = BS -> RIS r, S_{rs} = RIS s -> RIS r,
    g_{k,r} = RIS r -> user k. The walks are summed by dynamic programming over the bounce count (from the user
    side for K <= M, from the BS side otherwise, the orders of :func:`cascaded_channel`), so a fixed chain's links
    (:func:`ris_thz.channel.network.chain_links`) give :func:`cascaded_channel` bit for bit.

    Args:
        links: :class:`ris_thz.channel.network.NetworkLinks` (its ``bs``, ``ris``, ``users`` link dicts).
        w: [B, K, M] direct links.
        phases: R complex tensors [B, N_r], one per RIS.
        max_bounces: L_max (default ``links.max_bounces``): walks of more reflections are left out
            (:func:`network_truncation_error`).

    Returns:
        [B, K, M] complex.
    """
    if len(phases) != len(links.ris_elements):
        raise ValueError(f"phases: expected one tensor per RIS ({len(links.ris_elements)}), got {len(phases)}")
    bounces = links.max_bounces if max_bounces is None else int(max_bounces)
    total = None

    def add(term):
        nonlocal total
        total = term if total is None else total + term

    K, M = w.shape[-2], w.shape[-1]
    if K <= M:
        # y[r] [B, K, N_r]: what reaches the users from RIS r's exit after the bounces so far
        y = dict(links.users)
        for bounce in range(bounces):
            z = {r: y_r * phases[r].unsqueeze(-2) for r, y_r in y.items()}
            for r, z_r in z.items():
                if r in links.bs:
                    add(z_r @ links.bs[r])
            if bounce + 1 == bounces:
                break
            y = {}
            for (r, s), S in links.ris.items():
                if r in z:
                    t = z[r] @ S
                    y[s] = t if s not in y else y[s] + t
    else:
        # x[r] [B, N_r, M]: the field RIS r re-radiates after the bounces so far
        x = {r: phases[r].unsqueeze(-1) * T for r, T in links.bs.items()}
        for bounce in range(bounces):
            for r, x_r in x.items():
                if r in links.users:
                    add(links.users[r] @ x_r)
            if bounce + 1 == bounces:
                break
            incident = {}
            for (r, s), S in links.ris.items():
                if s in x:
                    t = S @ x[s]
                    incident[r] = t if r not in incident else incident[r] + t
            x = {r: phases[r].unsqueeze(-1) * a for r, a in incident.items()}
    return w if total is None else total + w


def network_truncation_error(links, w: Tensor, phases: Sequence[Tensor], max_bounces: int | None = None) -> Tensor:
    """Relative size of what :func:`network_channel` leaves out at ``max_bounces`` (default ``links.max_bounces``):
    ||h(L + 1) - h(L)||_F / ||h(L) - w||_F per realisation [B], the walks of exactly L + 1 reflections against
    the reflected part kept (each further bounce is smaller again by about the same factor, N^2 beta^2 of a
    RIS-RIS link). 0 where no walk reaches the users."""
    bounces = links.max_bounces if max_bounces is None else int(max_bounces)
    kept = network_channel(links, w, phases, bounces)
    more = network_channel(links, w, phases, bounces + 1)
    reflected = (kept - w).abs().square().sum((-2, -1)).sqrt()
    left_out = (more - kept).abs().square().sum((-2, -1)).sqrt()
    return torch.where(reflected > 0, left_out / reflected.clamp_min(torch.finfo(reflected.dtype).tiny),
                       torch.zeros_like(reflected))


def hop_factors(H: Sequence[Tensor], g: Tensor, phases: Sequence[Tensor], hop: int) -> tuple[Tensor, Tensor]:
    """The composite channel is linear in one hop's phases: h_k^T = (l_k * theta_i)^T R_i + w_k (eq. sys_1).

    Args:
        hop: 0-based hop index i - 1 (other hops' phases fixed).
    Returns:
        (R_i [B, N_i, M] = H_i Phi_{i-1} ... Phi_1 H_1, L_i [B, K, N_i] whose row k is
        l_k^T = g_k^T Phi_I H_I ... Phi_{i+1} H_{i+1}).
    """
    R = H[0]
    for i in range(1, hop + 1):
        R = H[i] @ (phases[i - 1].unsqueeze(-1) * R)
    L = g
    for i in range(len(H) - 1, hop, -1):
        L = (L * phases[i].unsqueeze(-2)) @ H[i]
    return R, L


def received_gains(h_eff: Tensor, F: Tensor) -> Tensor:
    """|h_k^T f_j|^2 for all user pairs: [B, K(receiver), K(stream)] real."""
    return (h_eff @ F).abs().square()


def sinr(h_eff: Tensor, F: Tensor, noise_power: Tensor | float) -> Tensor:
    """SINR of every user (eq. sys_3): rho_k = |h_k^T f_k|^2 / (sum_{j != k} |h_k^T f_j|^2 + sigma^2).

    Args:
        h_eff: [B, K, M] composite channel from :func:`cascaded_channel`.
        F: [B, M, K] precoder.
        noise_power: sigma_n^2 in W, scalar or [B].

    Returns:
        [B, K] real, linear scale.
    """
    gains = received_gains(h_eff, F)
    signal = torch.diagonal(gains, dim1=-2, dim2=-1)
    interference = gains.sum(-1) - signal
    return signal / (interference + per_sample(noise_power, signal))


def per_sample(value, like: Tensor, trailing: int = 1) -> Tensor:
    """A scalar or per-sample [B] quantity (noise power, P_t) as a real tensor on ``like``'s device that
    broadcasts against [B, *trailing dims] (a scalar stays 0-d)."""
    t = torch.as_tensor(value, dtype=real_dtype(like.dtype), device=like.device)
    return t.reshape(-1, *([1] * trailing)) if t.ndim == 1 else t


def user_rates(h_eff: Tensor, F: Tensor, noise_power: Tensor | float) -> Tensor:
    """R_k = log2(1 + rho_k) in bit/s/Hz (eq. sys_6, summands): [B, K]."""
    return torch.log2(1.0 + sinr(h_eff, F, noise_power))


def sum_rate(h_eff: Tensor, F: Tensor, noise_power: Tensor | float) -> Tensor:
    """C = sum_k log2(1 + rho_k) in bit/s/Hz (eq. sys_6): [B]."""
    return user_rates(h_eff, F, noise_power).sum(-1)


def throughput_bps(rate_bps_hz: Tensor, bandwidth_hz: float) -> Tensor:
    """Throughput in bit/s = bandwidth x spectral efficiency (the paper's Gbps axes use 12 GHz)."""
    return rate_bps_hz * bandwidth_hz


def normalize_power(F: Tensor, power: Tensor | float, eps: float = 1e-30) -> Tensor:
    """Scale F so that tr(F F^H) = P_t (the actor's normalisation layer, constraint of eq. BD_1).

    Args:
        F: [B, M, K] complex.
        power: P_t in W, scalar or [B].
    """
    norm_sq = F.abs().square().sum(dim=(-2, -1), keepdim=True)
    return F * torch.sqrt(per_sample(power, norm_sq, 2) / norm_sq.clamp_min(eps))


def project_unit_modulus(theta: Tensor, eps: float = 1e-20) -> Tensor:
    """Closest unit-modulus vector, theta / |theta| (|Phi_i(n, n)| = 1, eq. BD_1); zeros map to 1."""
    mag = theta.abs()
    ones = torch.ones_like(theta)
    return torch.where(mag > eps, theta / mag.clamp_min(eps), ones)


def phases_from_angles(angles: Tensor) -> Tensor:
    """theta = exp(j phi) for phase shifts phi in rad (the paper's phi_{n_i} in [0, 2 pi))."""
    return torch.polar(torch.ones_like(angles), angles)


def random_phases(batch_size: int, ris_elements: Sequence[int], *, generator: torch.Generator | None = None,
                  device=None, dtype: torch.dtype = torch.complex64) -> list[Tensor]:
    """Uniform phase shifts phi ~ U[0, 2 pi) per element, theta = exp(j phi): I tensors [B, N_i]."""
    real = real_dtype(dtype)
    return [phases_from_angles(2 * torch.pi * torch.rand(batch_size, n, generator=generator, device=device, dtype=real))
            for n in ris_elements]


# ---- RIS element hardware: b-bit phases and the phase-dependent amplitude ------------------------
# The parameters are ris_thz.channel.ris_hardware.RISHardware, carried by Channels.ris_hardware. Every place that
# turns a phase vector into what the RIS realises calls feasible_phases (the solvers' outputs, the env's action
# projection, random search, the policies' phase heads); project_unit_modulus stays the continuous ideal
# projection used inside algorithms.
def phase_levels(bits: int, dtype: torch.dtype = torch.complex64, device=None) -> Tensor:
    """The 2^b uniform phases exp(j 2 pi m / 2^b), m = 0 .. 2^b - 1 of a b-bit element: [2^b] complex
    (Wu & Zhang, "Beamforming optimization for wireless network aided by IRS with discrete phase shifts",
    IEEE TCOM 2020). m = 0 is theta = 1 exactly, so theta = 1 is feasible at every resolution."""
    if bits < 1:
        raise ValueError(f"phase_bits: phase_levels needs bits >= 1, got {bits}")
    L = 2 ** int(bits)
    angles = 2 * torch.pi * torch.arange(L, device=device, dtype=real_dtype(dtype)) / L
    levels = torch.polar(torch.ones_like(angles), angles)
    levels[0] = 1.0  # theta = 1 exactly (ones_phases, the theta = 1 floor): on every grid, bit for bit
    return levels


def quantise_phase(theta: Tensor, bits: int) -> Tensor:
    """Nearest of the 2^b uniform phases (:func:`phase_levels`) to arg(theta), |result| = 1; bits = 0 is
    :func:`project_unit_modulus` (continuous phase). Zeros map to 1 (arg 0 = level 0), as in the projection.

    m* = round(arg(theta) 2^b / (2 pi)) mod 2^b: the level at the smallest angular distance, which is also the
    closest point of the discrete set in Euclidean distance (|e^{ja} - e^{jb}| grows with the angle |a - b|)."""
    if bits == 0:
        return project_unit_modulus(theta)
    levels = phase_levels(bits, theta.dtype, theta.device)
    L = levels.shape[0]
    index = torch.round(torch.angle(theta) * (L / (2 * torch.pi))).long().remainder(L)
    return levels[index]


def practical_amplitude(angle: Tensor, beta_min: float = 0.2, phi: float = 0.43 * math.pi,
                        alpha: float = 1.6) -> Tensor:
    """Reflection amplitude beta(psi) = (1 - beta_min) ((sin(psi - phi) + 1) / 2)^alpha + beta_min of a practical
    RIS element at phase shift psi (rad): real, in [beta_min, 1], minimum beta_min at psi = phi - pi / 2 and
    maximum 1 at psi = phi + pi / 2 (Abeywickrama, Zhang, Wu, Yuen, "Intelligent reflecting surface: practical
    phase shift model and beamforming optimization", IEEE TCOM 2020; defaults: their fitted element)."""
    return (1 - beta_min) * ((torch.sin(angle - phi) + 1) / 2).clamp_min(0) ** alpha + beta_min


def feasible_phases(theta: Tensor, hardware=None, straight_through: bool = False) -> Tensor:
    """The reflection coefficient c = beta(psi) exp(j psi) an element realises when commanded to arg(theta):
    psi = arg(theta) quantised to the element's 2^b levels (:func:`quantise_phase`), beta the practical
    amplitude (:func:`practical_amplitude`) or 1. Only arg(theta) matters, so the map is idempotent (a realised
    coefficient maps to itself). ``hardware`` is a :class:`ris_thz.channel.ris_hardware.RISHardware`; None or
    the ideal one returns :func:`project_unit_modulus` (eq. BD_1) unchanged.

    ``straight_through``: the value is the realised c (bit for bit), the gradient that of the continuous-phase
    map beta(arg theta) theta / |theta| (the straight-through estimator x + (q(x) - x).detach() around the
    quantiser, written q(x) + (x - x.detach()) so that the value is exactly q(x); Bengio, Leonard, Courville,
    arXiv:1308.3432, 2013), so a gradient-trained policy learns through b-bit phases."""
    if hardware is None or hardware.is_ideal:
        return project_unit_modulus(theta)
    unit = project_unit_modulus(theta)
    realised = quantise_phase(theta, hardware.phase_bits) if hardware.phase_bits else unit
    if hardware.amplitude == "practical":
        unit = unit * practical_amplitude(unit.angle(), hardware.beta_min, hardware.phi_rad,
                                          hardware.alpha).to(unit.dtype) if straight_through else unit
        realised = realised * practical_amplitude(torch.angle(realised).detach(), hardware.beta_min,
                                                  hardware.phi_rad, hardware.alpha).to(realised.dtype)
    if straight_through:  # = unit + (realised - unit).detach() in gradient; this form's value is realised exactly
        return realised.detach() + (unit - unit.detach())
    return realised


def element_candidates(hardware, dtype: torch.dtype = torch.complex64, device=None,
                       grid_bits: int = 6) -> Tensor | None:
    """The reflection coefficients one element can take, [L] complex, for a per-element exhaustive step: the 2^b
    levels times their amplitudes; with continuous phase and the practical amplitude a 2^grid_bits grid
    (64 levels, angular step 5.6 deg: the continuous optimum is not in closed form there). None for the ideal
    hardware (the closed-form step exp(j arg q) is exact)."""
    if hardware is None or hardware.is_ideal:
        return None
    return feasible_phases(phase_levels(hardware.phase_bits or grid_bits, dtype, device), hardware)


# ---- wideband OFDM: subcarriers folded into the batch, row b * S + s --------------------------------
def tie_phases(theta: Tensor, subcarriers: int) -> Tensor:
    """A frequency-flat RIS: the phases theta [B, N] of each realisation on all its S subcarrier rows,
    [B * S, N] (row b * S + s), as the wideband Channels of :mod:`ris_thz.channel.wideband` lay them out."""
    return theta if int(subcarriers) == 1 else theta.repeat_interleave(int(subcarriers), 0)


def true_time_delay_phases(angle: Tensor, frequency_ratio: Tensor) -> Tensor:
    """A true-time-delay RIS: element n delays by tau_n = angle_n / (2 pi f_c), so at f_s its phase is
    exp(j angle_n f_s / f_c) (the phase scales with frequency, no beam squint).

    Args:
        angle: [B, N] unwrapped phase in rad at the carrier f_c.
        frequency_ratio: [S] f_s / f_c.

    Returns:
        [B * S, N] complex (row b * S + s), unit modulus.
    """
    B, N = angle.shape
    scaled = angle.unsqueeze(1) * frequency_ratio.to(angle).view(1, -1, 1)
    return torch.polar(torch.ones_like(scaled), scaled).reshape(B * frequency_ratio.shape[0], N)


def subcarrier_mean(values: Tensor, subcarriers: int) -> Tensor:
    """The mean over each realisation's S subcarrier rows: values [B * S, ...] -> [B, ...]. Applied to the rows'
    sum rates it is the OFDM rate R = (1 / S) sum_s C_s in bit/s/Hz (throughput = bandwidth x R)."""
    S = int(subcarriers)
    return values if S == 1 else values.reshape(-1, S, *values.shape[1:]).mean(1)
