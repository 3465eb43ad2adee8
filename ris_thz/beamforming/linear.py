"""Closed-form linear precoders for a fixed composite channel h_eff [B, K, M].

All return F [B, M, K] with tr(F F^H) = P_t exactly (the optimum always uses full power).
"""

from __future__ import annotations

import torch

from ..runtime import small_inv
from ..system import normalize_power, per_sample

Tensor = torch.Tensor


def _require_zf_feasible(h_eff: Tensor, solver: str) -> None:
    K, M = h_eff.shape[-2], h_eff.shape[-1]
    if K > M:
        raise ValueError(
            f"users: {solver} needs K <= M (zero forcing needs a free dimension per user), got K={K} > M={M}; "
            "use 'rzf', 'wmmse' or 'method2', or select at most M users"
        )


def mrt(h_eff: Tensor, power: Tensor | float) -> Tensor:
    """Maximum-ratio transmission F = h_eff^H, scaled to full power (optimal for K = 1)."""
    return normalize_power(h_eff.mH, power)


def zf_directions(h_eff: Tensor) -> Tensor:
    """Pseudo-inverse directions H^H (H H^H)^{-1} [B, M, K]: h_k^T f_j = delta_kj (needs K <= M)."""
    _require_zf_feasible(h_eff, "zf")
    gram = h_eff @ h_eff.mH
    return h_eff.mH @ small_inv(gram)


def zf(h_eff: Tensor, power: Tensor | float) -> Tensor:
    """Zero-forcing with equal scaling of the pseudo-inverse columns (no inter-user interference)."""
    return normalize_power(zf_directions(h_eff), power)


def water_filling(gains: Tensor, power: Tensor | float) -> Tensor:
    """Powers p_k = max(0, mu - 1/a_k) with sum p_k = P that maximise sum log2(1 + a_k p_k).

    Args:
        gains: [B, K] positive effective SNR per unit power a_k.
        power: total power P (scalar or [B]).
    Returns:
        [B, K] non-negative powers summing to P.
    """
    B, K = gains.shape
    P = torch.as_tensor(power, dtype=gains.dtype, device=gains.device).expand(B)
    inv = 1.0 / gains.clamp_min(torch.finfo(gains.dtype).tiny)
    inv_sorted, order = torch.sort(inv, dim=-1)  # strongest users first
    counts = torch.arange(1, K + 1, device=gains.device, dtype=gains.dtype)
    mu = (P.unsqueeze(-1) + torch.cumsum(inv_sorted, -1)) / counts  # water level using the n best users
    active = mu > inv_sorted  # the n-th user is active under the level that uses n users
    n_active = active.sum(-1).clamp_min(1)
    level = mu.gather(-1, (n_active - 1).unsqueeze(-1))
    powers_sorted = (level - inv_sorted).clamp_min(0.0)
    return torch.empty_like(powers_sorted).scatter_(-1, order, powers_sorted)


def zf_water_filling(h_eff: Tensor, power: Tensor | float, noise_power: Tensor | float) -> Tensor:
    """ZF directions with water-filling over the interference-free user streams."""
    directions = zf_directions(h_eff)
    col_norm_sq = directions.abs().square().sum(-2)  # [B, K]
    noise = per_sample(noise_power, col_norm_sq)
    # Unit-norm columns: SINR_k = p_k / (sigma^2 ||pinv_k||^2), so a_k = 1 / (sigma^2 ||pinv_k||^2).
    gains = 1.0 / (noise * col_norm_sq)
    powers = water_filling(gains, power)
    unit = directions / col_norm_sq.sqrt().unsqueeze(-2)
    return unit * powers.sqrt().to(unit.dtype).unsqueeze(-2)


def closed_form_name(users: int, antennas: int) -> str:
    """The closed-form precoder used wherever F is not optimised: ``zf_wf`` when K <= M (zero forcing needs a
    free dimension per user), else ``rzf``."""
    return "zf_wf" if users <= antennas else "rzf"


def closed_form_precoder(h_eff: Tensor, power: Tensor | float, noise_power: Tensor | float) -> Tensor:
    """F of :func:`closed_form_name` for h_eff [B, K, M]: ZF + water-filling (K <= M) or RZF, full power."""
    K, M = h_eff.shape[-2:]
    if closed_form_name(K, M) == "zf_wf":
        return zf_water_filling(h_eff, power, noise_power)
    return rzf(h_eff, power, noise_power)


def rzf(h_eff: Tensor, power: Tensor | float, noise_power: Tensor | float) -> Tensor:
    """Regularised ZF / MMSE precoder H^H (H H^H + (K sigma^2 / P) I)^{-1}, full power. Any K."""
    K = h_eff.shape[-2]
    P, noise = per_sample(power, h_eff), per_sample(noise_power, h_eff)
    alpha = (K * noise / P).reshape(-1, 1, 1) if (P.ndim or noise.ndim) else K * noise / P
    eye = torch.eye(K, dtype=h_eff.dtype, device=h_eff.device)
    gram = h_eff @ h_eff.mH + alpha * eye
    return normalize_power(h_eff.mH @ small_inv(gram), power)
