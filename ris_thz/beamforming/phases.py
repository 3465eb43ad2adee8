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

The element sweep never needs A itself (building it costs N^2 K^2 per problem): with P = F F^H,
v_n = P conj(r_n) (r_n^T = row n of R_i) and the running composite channel h (it changes by the rank-one term
(theta_n' - theta_n) l_n r_n^T when element n moves), the quantities of one element update are

    (A theta - b)_n = sum_k conj(l_kn) (c_k h_k^T v_n - alpha_k omega_k u_k conj(r_n^T f_k)),
    A_nn = (sum_k c_k |l_kn|^2) ||F^T r_n||^2,

O(K M) per element (:func:`factored_element_sweep`, the same iterates as :func:`element_sweep`).

RIS hardware (:mod:`ris_thz.channel.ris_hardware`): with b-bit phases and / or the practical amplitude
an element takes one of the coefficients c_l of :func:`ris_thz.system.element_candidates` (the 2^b levels times
beta; continuous phase with the practical amplitude: a 64-level grid plus beta(arg q_n) exp(j arg q_n), the
unit-amplitude optimum's phase with its amplitude: exact over that set, the continuous optimum of
A_nn beta(psi)^2 - 2 beta(psi) Re(q_n e^{-j psi}) has no closed form). The element objective is still the 1-D
quadratic A_nn |c|^2 - 2 Re(conj(c) q_n), q_n = b_n - sum_{m != n} A_nm theta_m, so the step picks its exact
minimiser over the candidates and the current coefficient (:func:`best_candidate_step`): the sweep stays
monotone (Wu & Zhang, IEEE TCOM 2020, for one user and discrete phases; Abeywickrama et al., IEEE TCOM 2020,
for the practical amplitude).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from ..system import element_candidates, feasible_phases, hop_factors, project_unit_modulus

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


def best_candidate_step(q: Tensor, a_nn: Tensor, candidates: Tensor, current: Tensor, hardware=None,
                        candidate_power: Tensor | None = None) -> Tensor:
    """argmin over c in {candidates} U {current} of a_nn |c|^2 - 2 Re(conj(c) q): one element's exact step
    on a finite coefficient set (module doc). q [B] complex, a_nn [B] real >= 0, candidates [L], current [B]
    (kept where it is at least as good, so the step never raises the quadratic). ``hardware`` with continuous
    phase (the practical amplitude on a grid): the unit-amplitude optimum's phase arg(q) realised with its
    amplitude, beta(arg q) exp(j arg q), is one more candidate per problem (finer than the grid where it wins).
    ``candidate_power``: |candidates|^2 [L] (computed here when None; a sweep passes it once). Ties go to the
    current coefficient, then to the earlier grid level (never a needless move)."""

    def cost(c: Tensor) -> Tensor:  # a_nn |c|^2 - 2 Re(conj(c) q) for one coefficient per problem, c [B]
        return a_nn * (c.real.square() + c.imag.square()) - 2 * (c.conj() * q).real

    if candidate_power is None:
        candidate_power = candidates.real.square() + candidates.imag.square()
    # the grid: a_nn |c_l|^2 - 2 (Re q Re c_l + Im q Im c_l) as one real [B, 2] x [2, L] product
    grid_cost = torch.addmm(a_nn.unsqueeze(-1) * candidate_power, torch.view_as_real(q),
                            torch.view_as_real(candidates).t(), alpha=-2)
    best_cost, index = grid_cost.min(-1)
    best = candidates[index]
    if hardware is not None and not hardware.phase_bits:
        extra = feasible_phases(q, hardware)
        extra_cost = cost(extra)
        finer = extra_cost < best_cost
        best, best_cost = torch.where(finer, extra, best), torch.where(finer, extra_cost, best_cost)
    return torch.where(cost(current) <= best_cost, current, best)


def element_sweep(theta: Tensor, A: Tensor, b: Tensor, sweeps: int = 1, hardware=None) -> Tensor:
    """Gauss-Seidel element-wise exact minimisation of theta^H A theta - 2 Re(b^H theta), |theta_n| = 1
    (``hardware``: over the element's coefficients, :func:`best_candidate_step`)."""
    theta = theta.clone()
    N = theta.shape[-1]
    diag = torch.diagonal(A, dim1=-2, dim2=-1)
    candidates = element_candidates(hardware, theta.dtype, theta.device)
    power = None if candidates is None else candidates.real.square() + candidates.imag.square()
    for _ in range(sweeps):
        for n in range(N):
            s = (A[:, n, :] * theta).sum(-1) - diag[:, n] * theta[:, n]
            if candidates is None:
                theta[:, n] = project_unit_modulus(b[:, n] - s)
            else:
                theta[:, n] = best_candidate_step(b[:, n] - s, diag[:, n].real, candidates, theta[:, n], hardware,
                                                  power)
    return theta


def factored_element_sweep(
    theta: Tensor, h: Tensor, R: Tensor, L: Tensor, F: Tensor, u: Tensor, omega: Tensor, sweeps: int = 1,
    hardware=None,
) -> Tensor:
    """:func:`element_sweep` on the quadratic of :func:`wmmse_phase_quadratic` (alpha = 1) without forming A
    (module doc): theta [B, N] of the hop, h [B, K, M] the composite channel at theta, (R, L) its hop factors;
    ``hardware`` (a RISHardware, None = ideal): the step is :func:`best_candidate_step` over its coefficients."""
    B, K, M = h.shape
    candidates = element_candidates(hardware, theta.dtype, theta.device)
    power = None if candidates is None else candidates.real.square() + candidates.imag.square()
    ck = omega * (u.real.square() + u.imag.square())  # c_k = omega_k |u_k|^2
    RF = R @ F  # [B, N, K], entry (n, k) = r_n^T f_k
    lam = (ck.unsqueeze(-1) * L).conj()  # [B, K, N] = c_k conj(l_kn)
    # sum_k alpha_k omega_k u_k conj(l_kn r_n^T f_k): the part of b_n without the direct link (that part enters
    # through h, which includes w).
    sig = ((omega.to(u.dtype) * u).unsqueeze(-1) * (L * RF.transpose(-2, -1)).conj()).sum(-2)  # [B, N]
    A_diag = ((ck.unsqueeze(-1) * (L.real.square() + L.imag.square())).sum(-2)
              * (RF.real.square() + RF.imag.square()).sum(-1))  # [B, N]
    # Element-major slices, made once: the loop below reads one element's terms per step.
    lam_n = lam.permute(2, 0, 1).unsqueeze(-2).contiguous().unbind(0)  # N x [B, 1, K]
    l_n = L.permute(2, 0, 1).unsqueeze(-1).contiguous().unbind(0)  # N x [B, K, 1]
    r_n = R.transpose(0, 1).unsqueeze(-2).contiguous().unbind(0)  # N x [B, 1, M]
    v_n = (R @ (F @ F.mH)).conj().transpose(0, 1).unsqueeze(-1).contiguous().unbind(0)  # N x [B, M, 1] = P conj(r_n)
    th = list(theta.t().unbind(0))
    h = h.clone()
    for _ in range(sweeps):
        # A_nn theta_n + sig_n: theta_n only changes at its own step, so this is fixed for the whole sweep.
        fixed = (sig + A_diag * torch.stack(th, -1)).t().unbind(0)
        for n in range(len(th)):
            grad = torch.bmm(lam_n[n], torch.bmm(h, v_n[n])).view(B)  # sum_k c_k conj(l_kn) h_k^T v_n
            if candidates is None:
                new = torch.sgn(fixed[n] - grad)  # exp(j arg(b_n - sum_{m != n} A_nm theta_m))
            else:  # exact over the hardware's coefficients (module doc)
                new = best_candidate_step(fixed[n] - grad, A_diag[:, n], candidates, th[n], hardware, power)
            h.addcmul_(l_n[n] * (new - th[n]).view(B, 1, 1), r_n[n])
            th[n] = new
    theta = torch.stack(th, -1)
    # sgn(0) = 0 only where the element carries no signal (l_n = 0 or r_n = 0, so h is unaffected): any phase is
    # optimal there; take 1.
    return torch.where(theta == 0, torch.ones_like(theta), theta).contiguous()


def mm_step(theta: Tensor, A: Tensor, b: Tensor, steps: int = 1, hardware=None) -> Tensor:
    """Majorisation-minimisation updates theta <- exp(j arg((lambda I - A) theta + b)), lambda = ||A||_F
    (``hardware``: the step's phases realised by :func:`ris_thz.system.feasible_phases`; no longer a monotone
    step there, AO's per-channel guard rejects a step that lowers the rate)."""
    lam = torch.linalg.matrix_norm(A).to(A.dtype).unsqueeze(-1)
    for _ in range(steps):
        theta = feasible_phases(lam * theta - (A @ theta.unsqueeze(-1)).squeeze(-1) + b, hardware)
    return theta


def quadratic_value(theta: Tensor, A: Tensor, b: Tensor) -> Tensor:
    """theta^H A theta - 2 Re(b^H theta): [B] real (used by the tests)."""
    quad = (theta.conj().unsqueeze(-2) @ A @ theta.unsqueeze(-1)).squeeze(-1).squeeze(-1).real
    return quad - 2 * (b.conj() * theta).sum(-1).real
