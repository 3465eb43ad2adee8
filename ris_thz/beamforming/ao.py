"""Alternating optimisation (AO) of the precoder and every hop's phases (the paper's AO benchmark for I = 1).

Block-coordinate descent on the WMMSE objective of Shi et al. 2011 (precoder block in closed form, see
:mod:`.wmmse`) and the closed-form phase blocks of Guo et al. 2020 / Wu & Zhang 2019 (see :mod:`.phases`),
cycling hop by hop for I >= 2 with the hop-linear form h_k^T = theta_i^T diag(l_k) R_i + w_k^T. One
iteration = WMMSE blocks (u, omega) -> F -> for each hop i: (u, omega) -> theta_i. Every block is an exact
minimiser, so the sum rate never decreases; as a guard against floating-point round-off a phase update that
lowers the sum rate is rejected per channel, and after the blocks a safeguarded extrapolation of the phases
along their last move, theta + beta (theta - theta_prev) projected to |theta| = 1, is kept only where it
raises the sum rate (beta grows x1.5 on success up to ``max_extrapolation``, resets to 1 on failure).

Restarts run as an extra batch dimension and the best restart of every channel is returned. Start 0 uses
``phases`` / ``phase_init``; the others are the best of ``screen`` random draws each, scored with the ZF
water-filling sum rate (screened multi-start, :func:`~.base.multistart_phases`). WMMSE-AO creeps at high
SNR (the MSE surrogate is very curved in the signal amplitude), so the good default is several screened
starts with a few hundred iterations rather than one long run.
"""

from __future__ import annotations

import torch

from ..system import project_unit_modulus
from .base import Problem, best_of_restarts, multistart_phases, select_restart
from .phases import element_sweep, hop_factors, mm_step, wmmse_phase_quadratic
from .linear import closed_form_precoder
from .wmmse import mmse_receivers_and_weights, wmmse_precoder_step

Tensor = torch.Tensor


def _blocks(h: Tensor, F: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """(u, omega, sum rate) at (h, F) of the normalised problem; omega = 1 + SINR, so rate = sum log2 omega."""
    u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
    return u, omega, torch.log2(omega).sum(-1)


def alternating_optimisation(
    problem: Problem,
    *,
    phases=None,
    phase_init: str = "random",
    restarts: int = 4,
    screen: int = 16,
    max_iters: int = 600,
    tol: float = 1e-6,
    patience: int = 20,
    phase_update: str = "auto",
    sweeps: int = 1,
    extrapolate: bool = True,
    max_extrapolation: float = 8.0,
) -> dict:
    """AO on a normalised problem (unit noise and power). See :func:`ris_thz.beamforming.solve` for the
    options; returns the solver dict (F, phases, history [T, B] best-restart sum rate, iterations, info)."""
    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts}")
    if max_iters < 0:
        raise ValueError(f"max_iters: must be >= 0, got {max_iters}")
    if phase_update not in ("auto", "element", "mm"):
        raise ValueError(f"phase_update: expected 'auto', 'element' or 'mm', got {phase_update!r}")
    B = problem.batch_size
    theta = multistart_phases(problem, phases, phase_init, restarts, screen)
    prob = problem.repeat(restarts)
    H, g, w = prob.H, prob.g, prob.w
    modes = [
        ("element" if n <= 32 else "mm") if phase_update == "auto" else phase_update for n in prob.ris_elements
    ]

    h = prob.h_eff(theta)
    F = closed_form_precoder(h, 1.0, 1.0)
    u, omega, rate = _blocks(h, F)
    history = [best_of_restarts(rate, restarts)[0]]
    beta = torch.full_like(rate, 1.0)  # per-problem extrapolation factor
    prev = [t.clone() for t in theta]
    stall, it, rejected, accepted_extra = 0, 0, 0, 0
    for it in range(1, max_iters + 1):
        start_rate = rate
        F = wmmse_precoder_step(h, u, omega, 1.0, 1.0)
        u, omega, rate = _blocks(h, F)
        for i in range(prob.num_hops):
            R, L = hop_factors(H, g, theta, i)
            A, b = wmmse_phase_quadratic(R, L, w, F, u, omega)
            new = element_sweep(theta[i], A, b, sweeps) if modes[i] == "element" else mm_step(theta[i], A, b, sweeps)
            cand = theta[:i] + [new] + theta[i + 1 :]
            h_new = prob.h_eff(cand)
            blocks = _blocks(h_new, F)
            keep = blocks[2] >= rate
            rejected += int((~keep).sum())
            theta[i] = torch.where(keep.unsqueeze(-1), new, theta[i])
            h = torch.where(keep.view(-1, 1, 1), h_new, h)
            u, omega, rate = (torch.where(keep.view(-1, *[1] * (x.ndim - 1)), x, y) for x, y in zip(blocks, (u, omega, rate)))
        if extrapolate:
            # Safeguarded extrapolation along the last phase move (accepted only where it raises the rate).
            cand = [project_unit_modulus(t + beta.unsqueeze(-1) * (t - p)) for t, p in zip(theta, prev)]
            h_new = prob.h_eff(cand)
            blocks = _blocks(h_new, F)
            keep = blocks[2] > rate
            accepted_extra += int(keep.sum())
            prev = [t.clone() for t in theta]
            theta = [torch.where(keep.unsqueeze(-1), c, t) for c, t in zip(cand, theta)]
            h = torch.where(keep.view(-1, 1, 1), h_new, h)
            u, omega, rate = (torch.where(keep.view(-1, *[1] * (x.ndim - 1)), x, y) for x, y in zip(blocks, (u, omega, rate)))
            beta = torch.where(keep, (beta * 1.5).clamp_max(max_extrapolation), torch.full_like(beta, 1.0))
        history.append(best_of_restarts(rate, restarts)[0])
        improved = float(((rate - start_rate) / start_rate.abs().clamp_min(1.0)).max())
        stall = stall + 1 if improved < tol else 0
        if stall >= patience:
            break
    best, idx = best_of_restarts(rate, restarts)
    return {
        "F": select_restart(F, idx, restarts),
        "phases": [select_restart(t, idx, restarts) for t in theta],
        "history": torch.stack(history),
        "iterations": it,
        "info": {"restarts": restarts, "phase_update": modes, "rejected_phase_updates": rejected,
                 "accepted_extrapolations": accepted_extra},
    }
