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
theta_i   ``phases[i-1]``        [B, N_i]         diagonal of Phi_i, |theta| = 1
F         ``F``                  [B, M, K]        digital precoder, column k is f_k
h_k       ``cascaded_channel``   [B, K, M]        composite channel (row k is h_k^T)
========  =====================  ====================================================
"""

from __future__ import annotations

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
