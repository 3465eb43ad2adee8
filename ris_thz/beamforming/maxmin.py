"""Paper Method II (Section IV.C.2, Algorithm 3): max-min SINR precoder by uplink-downlink duality.

Wiesel, Eldar, Shamai, "Linear precoding via conic optimization for fixed MIMO receivers", IEEE TSP 2006;
Schubert & Boche, IEEE TVT 2004. With a_k = conj(h_k) (so h_k^T f = a_k^H f):

1. uplink powers: fixed point q_k <- 1 / (a_k^H (sigma^2 I + sum_{j != k} q_j a_j a_j^H)^{-1} a_k),
   renormalised to sum_k q_k = P (eq. BD_33c; the normalised iteration converges to the balanced point);
   by Sherman-Morrison a_k^H S_{-k}^{-1} a_k = x_k / (1 - q_k x_k), x_k = a_k^H S^{-1} a_k, so one M x M
   inverse per iteration serves all users;
2. directions: the MMSE filters v_k ∝ S_{-k}^{-1} a_k ∝ S^{-1} a_k, unit norm (eq. BD_33b);
3. downlink powers for these directions: with G_kl = |h_k^T v_l|^2 the balanced SINR gamma and p solve
   (diag(G) / gamma - offdiag(G)) p = sigma^2 1, 1^T p = P (eqs. BD_35-BD_37); 1 / gamma is the Perron root of
   the extended coupling matrix [[D^-1 O, sigma^2 D^-1 1], [1^T D^-1 O / P, sigma^2 1^T D^-1 1 / P]].

All K SINRs are then equal to the max-min value. Works for any K (no null space needed).
"""

from __future__ import annotations

import torch

from ..runtime import small_eigvals, small_solve

Tensor = torch.Tensor


def _col(x, like: Tensor) -> Tensor:
    t = torch.as_tensor(x, dtype=like.dtype, device=like.device)
    return t.reshape(-1, 1) if t.ndim else t.reshape(1, 1)


def uplink_covariance(h_eff: Tensor, q: Tensor, noise_power) -> Tensor:
    """S = sigma^2 I + sum_j q_j conj(h_j) h_j^T: [B, M, M]."""
    A = h_eff.mH  # [B, M, K]
    M = A.shape[-2]
    eye = torch.eye(M, dtype=A.dtype, device=A.device)
    noise = _col(noise_power, h_eff.real).unsqueeze(-1).to(A.dtype)
    return noise * eye + (A * q.unsqueeze(-2).to(A.dtype)) @ A.mH


def uplink_maxmin_powers(h_eff: Tensor, power, noise_power, max_iters: int = 200, tol: float = 1e-6):
    """Normalised fixed point of step 1 (module doc): q [B, K] (sum P) and the iterations used.

    Runs in complex128 (at high SNR q_k x_k -> 1 and the Sherman-Morrison form 1 - q_k x_k cancels in
    complex64); stops when max_k |q_k^new - q_k| / P < tol. Returns q in the real dtype of ``h_eff``.
    """
    out_dtype = h_eff.real.dtype
    h_eff = h_eff.to(torch.complex128)
    B, K, M = h_eff.shape
    real = h_eff.real.dtype
    P = _col(power, h_eff.real)
    q = P.expand(B, K) / K
    it = 0
    for it in range(1, max_iters + 1):
        S = uplink_covariance(h_eff, q, noise_power)
        X = small_solve(S, h_eff.mH)  # S^{-1} a_k, [B, M, K]
        x = (h_eff.transpose(-2, -1) * X).sum(-2).real.clamp_min(torch.finfo(real).tiny)  # a_k^H S^-1 a_k
        q_new = (1.0 - q * x) / x
        q_new = q_new.clamp_min(0.0)
        q_new = q_new * (P / q_new.sum(-1, keepdim=True).clamp_min(torch.finfo(real).tiny))
        change = ((q_new - q).abs() / P).max()
        q = q_new
        if float(change) < tol:
            break
    return q.to(out_dtype), it


def mmse_directions(h_eff: Tensor, q: Tensor, noise_power) -> Tensor:
    """Unit-norm MMSE filters v_k ∝ S^{-1} conj(h_k): [B, M, K] (step 2)."""
    V = small_solve(uplink_covariance(h_eff, q, noise_power), h_eff.mH)
    return V / V.norm(dim=-2, keepdim=True).clamp_min(torch.finfo(h_eff.real.dtype).tiny)


def balanced_sinr(G: Tensor, power, noise_power) -> Tensor:
    """Max-min SINR gamma [B] for fixed unit directions with gain matrix G [B, K, K] (step 3, Perron root)."""
    Gd = G.double()
    B, K, _ = Gd.shape
    D = torch.diagonal(Gd, dim1=-2, dim2=-1)
    O = Gd - torch.diag_embed(D)
    P = _col(power, Gd)  # [B or 1, 1]
    s2 = _col(noise_power, Gd)
    top = torch.cat([O / D.unsqueeze(-1), (s2 / D).unsqueeze(-1)], dim=-1)  # [B, K, K+1]
    bottom = top.sum(-2, keepdim=True) / P.unsqueeze(-1)  # 1^T [...] / P
    ext = torch.cat([top, bottom], dim=-2)  # [B, K+1, K+1]
    lam = small_eigvals(ext).real.max(-1).values
    return (1.0 / lam).to(G.dtype)


def downlink_powers(G: Tensor, gamma: Tensor, noise_power) -> Tensor:
    """p solving (diag(G) / gamma - offdiag(G)) p = sigma^2 1 (eq. BD_37): [B, K]."""
    Gd = G.double()
    D = torch.diagonal(Gd, dim1=-2, dim2=-1)
    O = Gd - torch.diag_embed(D)
    s2 = _col(noise_power, Gd)
    system = torch.diag_embed(D / gamma.double().unsqueeze(-1)) - O
    rhs = s2.expand(Gd.shape[0], Gd.shape[1])
    return small_solve(system, rhs).clamp_min(0.0).to(G.dtype)


def maxmin_precoder(h_eff: Tensor, power, noise_power, max_iters: int = 200, tol: float = 1e-6):
    """Method II precoder F [B, M, K] (tr = P), the common SINR gamma [B] and uplink iterations used."""
    q, it = uplink_maxmin_powers(h_eff, power, noise_power, max_iters, tol)
    V = mmse_directions(h_eff, q, noise_power)
    G = (h_eff @ V).abs().square()
    gamma = balanced_sinr(G, power, noise_power)
    p = downlink_powers(G, gamma, noise_power)
    P = _col(power, p)
    p = p * (P / p.sum(-1, keepdim=True))  # removes the last rounding error of the linear solve
    return V * p.sqrt().to(V.dtype).unsqueeze(-2), gamma, it
