"""Weighted MMSE precoding for a fixed composite channel (Shi, Razaviyayn, Luo, He, IEEE TSP 2011).

Sum-power form used here. The optimum of max_F sum_k alpha_k log2(1 + rho_k(F)) s.t. tr(F F^H) <= P uses
full power (every SINR grows when F is scaled up), so it equals the unconstrained, scale-invariant problem
max_F sum_k alpha_k log2(1 + rho_k(sqrt(P) F / ||F||_F)), whose SINRs are

    rho_k = |h_k^T f_k|^2 / (sum_{j != k} |h_k^T f_j|^2 + sigma^2 ||F||_F^2 / P).

Shi's block-coordinate descent on sum_k alpha_k (omega_k e_k - log omega_k) applied to this form has the
closed-form blocks (no bisection on the Lagrange multiplier):

    u_k     = h_k^T f_k / T_k,          T_k = sum_j |h_k^T f_j|^2 + sigma^2 ||F||^2 / P
    omega_k = T_k / (T_k - |h_k^T f_k|^2) = 1 + rho_k
    f_k     = (Q + (sigma^2 / P) sum_l c_l I)^{-1} alpha_k omega_k u_k conj(h_k),
              Q = sum_l c_l conj(h_l) h_l^T,  c_l = alpha_l omega_l |u_l|^2

Each block is an exact minimiser, so the weighted sum rate is monotone non-decreasing (Shi 2011, Thm. 3)
and F is finally scaled to tr(F F^H) = P without changing any SINR.
Shapes: h_eff [B, K, M] (row k is h_k^T), F [B, M, K], alpha [K] or [B, K].
"""

from __future__ import annotations

import torch

from ..runtime import small_solve
from ..system import normalize_power, per_sample, sum_rate
from .linear import closed_form_precoder, rzf

Tensor = torch.Tensor


def mmse_receivers_and_weights(
    h_eff: Tensor, F: Tensor, power, noise_power
) -> tuple[Tensor, Tensor, Tensor]:
    """WMMSE auxiliary blocks u [B, K] complex, omega [B, K] real (= 1 + rho_k) and T [B, K] (see module doc)."""
    T_mat = h_eff @ F  # [B, K, K], entry (k, j) = h_k^T f_j
    gains = T_mat.abs().square()
    signal_amp = torch.diagonal(T_mat, dim1=-2, dim2=-1)
    noise = per_sample(noise_power, gains) * F.abs().square().sum(dim=(-2, -1)).unsqueeze(-1) / per_sample(power, gains)
    total = gains.sum(-1) + noise
    u = signal_amp / total.to(T_mat.dtype)
    omega = total / (total - signal_amp.abs().square()).clamp_min(torch.finfo(total.dtype).tiny)
    return u, omega, total


def wmmse_precoder_step(h_eff: Tensor, u: Tensor, omega: Tensor, power, noise_power, alpha=None) -> Tensor:
    """Exact minimiser of the WMMSE objective over F for fixed (u, omega) (module doc), full power."""
    M = h_eff.shape[-1]
    real = h_eff.real.dtype
    a = omega if alpha is None else omega * torch.as_tensor(alpha, dtype=real, device=h_eff.device)
    c = a * u.abs().square()  # [B, K]
    reg = per_sample(noise_power, c) / per_sample(power, c) * c.sum(-1, keepdim=True)  # [B, 1]
    A = h_eff.mH  # [B, M, K], column k is conj(h_k)
    Q = (A * c.unsqueeze(-2).to(A.dtype)) @ A.mH
    eye = torch.eye(M, dtype=A.dtype, device=A.device)
    rhs = A * (a.to(A.dtype) * u).unsqueeze(-2)
    F = small_solve(Q + reg.unsqueeze(-1).to(A.dtype) * eye, rhs)
    return normalize_power(F, power)


def unrolled_iterations(name: str) -> int | None:
    """T of a ``wmmse<T>`` precoder name (``wmmse3`` -> 3), else None (``wmmse`` is the converged solver)."""
    name = str(name)
    return int(name[5:]) if name.startswith("wmmse") and name[5:].isdigit() else None


def unrolled_wmmse(h_eff: Tensor, iters: int, power=1.0, noise_power=1.0) -> Tensor:
    """``iters`` WMMSE block updates (u, omega) -> F from RZF, with no early stop and no data-dependent branch:
    differentiable end to end (a learner's precoder inside its sum-rate loss; env.phases_precoder=wmmse<T>).
    Runs on the normalised channel h sqrt(P_t) / sigma_n (SINRs are invariant) and returns F [B, M, K] with
    tr(F F^H) = P_t."""
    h = h_eff * (per_sample(power, h_eff, 2) / per_sample(noise_power, h_eff, 2)).sqrt().to(h_eff.dtype)
    F = rzf(h, 1.0, 1.0)
    for _ in range(int(iters)):
        u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
        F = wmmse_precoder_step(h, u, omega, 1.0, 1.0)
    return normalize_power(F, power)


def wmmse(
    h_eff: Tensor,
    power,
    noise_power,
    *,
    F0: Tensor | None = None,
    max_iters: int = 100,
    tol: float = 1e-6,
    alpha=None,
) -> tuple[Tensor, Tensor]:
    """WMMSE precoder (Shi et al. 2011, Algorithm 1, sum-power form of the module doc), batched.

    Args:
        h_eff: [B, K, M] composite channel.
        power: P_t (W), scalar or [B]. noise_power: sigma^2 (W), scalar or [B].
        F0: [B, M, K] start (default :func:`~.linear.closed_form_precoder`).
        max_iters: maximum iterations; stops early when every channel improves by < tol (relative).
        alpha: user weights [K] or [B, K] (default 1: sum rate).

    Returns:
        F [B, M, K] with tr(F F^H) = P_t and the history [T + 1, B] of sum rates (bit/s/Hz, unweighted).
    """
    F = closed_form_precoder(h_eff, power, noise_power) if F0 is None else normalize_power(F0, power)
    noise = per_sample(noise_power, h_eff.real).squeeze(-1)
    history = [sum_rate(h_eff, F, noise)]
    for _ in range(max_iters):
        u, omega, _ = mmse_receivers_and_weights(h_eff, F, power, noise_power)
        F = wmmse_precoder_step(h_eff, u, omega, power, noise_power, alpha)
        history.append(sum_rate(h_eff, F, noise))
        gain = history[-1] - history[-2]
        if bool((gain <= tol * history[-2].abs().clamp_min(1.0)).all()):
            break
    return F, torch.stack(history)


__all__ = ["mmse_receivers_and_weights", "wmmse", "wmmse_precoder_step"]
