"""Phase-shift blocks: the hop-by-hop linear form of the composite channel and closed-form phase updates.

With every other hop fixed the composite channel is affine in the phases theta_i of hop i:

    h_k^T = theta_i^T diag(l_k) R_i + w_k^T,   R_i = H_i Phi_{i-1} ... Phi_1 H_1   [N_i, M]
                                              l_k^T = g_k^T Phi_I H_I ... Phi_{i+1} H_{i+1}   [N_i]

so h_k^T f_j = theta_i^T c_kj + d_kj with c_kj = l_k ⊙ (R_i f_j) and d_kj = w_k^T f_j, and every single-hop
phase method applies hop by hop (block-coordinate descent over hops).

For fixed WMMSE blocks (u, omega) (Shi 2011; Guo et al., "Weighted sum-rate maximization for RIS aided
wireless networks", IEEE TWC 2020) the objective in theta_i is the quadratic

    theta^H A theta - 2 Re(b^H theta),   A = sum_k c_k sum_j conj(c_kj) c_kj^T,  c_k = alpha_k omega_k |u_k|^2
                                         b = sum_k alpha_k omega_k u_k conj(c_kk) - sum_k c_k sum_j d_kj conj(c_kj)

minimised over |theta_n| = 1 either element by element, theta_n = exp(j arg(b_n - sum_{m != n} A_nm theta_m))
(exact block minimiser, Wu & Zhang 2019 for one user), or by the vectorised majorisation-minimisation step
theta <- exp(j arg((lambda I - A) theta + b)), lambda = ||A||_F >= lambda_max(A) (Pan et al. 2020).
Both never increase the quadratic, hence never decrease the WMMSE-bound sum rate.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from ..system import hop_factors, project_unit_modulus

Tensor = torch.Tensor


def wmmse_phase_quadratic(
    R: Tensor, L: Tensor, w: Tensor, F: Tensor, u: Tensor, omega: Tensor, alpha: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """(A [B, N, N] Hermitian PSD, b [B, N]) of the WMMSE objective in one hop's phases (module doc)."""
    RF = R @ F  # [B, N, K], column j = R f_j
    C = L.unsqueeze(-2) * RF.transpose(-2, -1).unsqueeze(-3)  # [B, K(k), K(j), N] = c_kj
    d = w @ F  # [B, K, K]
    a = omega if alpha is None else omega * alpha
    ck = a * u.abs().square()  # [B, K]
    B, K, _, N = C.shape
    X = (C * ck.sqrt().to(C.dtype).view(B, K, 1, 1)).reshape(B, K * K, N)
    A = X.mH @ X
    diag_c = torch.diagonal(C, dim1=-3, dim2=-2).transpose(-2, -1)  # [B, K, N] = c_kk
    b = ((a.to(C.dtype) * u).unsqueeze(-1) * diag_c.conj()).sum(-2)
    b = b - (ck.to(C.dtype).view(B, K, 1, 1) * d.unsqueeze(-1) * C.conj()).sum(dim=(-3, -2))
    return A, b


def element_sweep(theta: Tensor, A: Tensor, b: Tensor, sweeps: int = 1) -> Tensor:
    """Gauss-Seidel element-wise exact minimisation of theta^H A theta - 2 Re(b^H theta), |theta_n| = 1."""
    theta = theta.clone()
    N = theta.shape[-1]
    diag = torch.diagonal(A, dim1=-2, dim2=-1)
    for _ in range(sweeps):
        for n in range(N):
            s = (A[:, n, :] * theta).sum(-1) - diag[:, n] * theta[:, n]
            theta[:, n] = project_unit_modulus(b[:, n] - s)
    return theta


def mm_step(theta: Tensor, A: Tensor, b: Tensor, steps: int = 1) -> Tensor:
    """Majorisation-minimisation updates theta <- exp(j arg((lambda I - A) theta + b)), lambda = ||A||_F."""
    lam = torch.linalg.matrix_norm(A).to(A.dtype).unsqueeze(-1)
    for _ in range(steps):
        theta = project_unit_modulus(lam * theta - (A @ theta.unsqueeze(-1)).squeeze(-1) + b)
    return theta


def quadratic_value(theta: Tensor, A: Tensor, b: Tensor) -> Tensor:
    """theta^H A theta - 2 Re(b^H theta): [B] real (used by the tests)."""
    quad = (theta.conj().unsqueeze(-2) @ A @ theta.unsqueeze(-1)).squeeze(-1).squeeze(-1).real
    return quad - 2 * (b.conj() * theta).sum(-1).real
