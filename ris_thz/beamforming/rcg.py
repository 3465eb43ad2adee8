"""Gradient ascent on the product of unit-modulus manifolds (and the power sphere), via torch autograd.

Phases are parametrised by their angles, theta = exp(j phi). For a real loss L with G = dL/dtheta* (what
torch autograd stores in ``.grad`` for a complex leaf: the conjugate-Wirtinger gradient) the angle gradient is
dL/dphi_n = 2 Im(conj(theta_n) G_n), i.e. the coordinate along the tangent j theta_n of the Riemannian
gradient grad_R = G - Re{G conj(theta)} theta of the unit-modulus manifold (Absil et al. 2008; used for RIS
by Yu et al. 2019 and Guo et al. 2020); moving phi and mapping back by exp(j phi) is an exact retraction.
Adam (elementwise, so every channel and restart stays an independent problem) drives the steps. The precoder is either

* ``"zf_wf"``: given in closed form by ZF water-filling of the current composite channel (needs K <= M);
  only the phases are optimised, the objective is the sum rate with that precoder;
* ``"rzf"``: regularised ZF in closed form (any K);
* ``"joint"``: a free variable X [B, M, K] on the power sphere, F = sqrt(P) X / ||X||_F.

The best iterate of every channel (over iterations and restarts) is kept, so the result is never below
the initial point. Optionally the precoder is finally refined by WMMSE (monotone) at the best phases.
"""

from __future__ import annotations

import torch

from ..system import normalize_power, sum_rate
from .base import Problem, best_of_restarts, initial_phases, select_restart
from .linear import closed_form_precoder, rzf, zf_water_filling
from .wmmse import wmmse

Tensor = torch.Tensor


def _precoder(mode: str, h: Tensor, X: Tensor | None) -> Tensor:
    if mode == "zf_wf":
        return zf_water_filling(h, 1.0, 1.0)
    if mode == "rzf":
        return rzf(h, 1.0, 1.0)
    return normalize_power(X, 1.0)


def riemannian_ascent(
    problem: Problem,
    *,
    phases=None,
    phase_init: str = "random",
    restarts: int = 8,
    max_iters: int = 400,
    lr: float = 0.1,
    lr_decay: float = 0.995,
    tol: float = 1e-6,
    patience: int = 50,
    precoder: str = "auto",
    polish_iters: int = 50,
) -> dict:
    """Manifold gradient ascent on a normalised problem; see the module doc and :func:`solve` options."""
    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts}")
    if max_iters < 0:
        raise ValueError(f"max_iters: must be >= 0, got {max_iters}")
    K, M = problem.num_users, problem.num_antennas
    if precoder == "auto":
        precoder = "zf_wf" if K <= M else "joint"
    if problem.num_hops == 0:  # no phases (I = 0): only the free precoder is left to optimise
        precoder = "joint"
    if precoder not in ("zf_wf", "rzf", "joint"):
        raise ValueError(f"precoder: expected 'auto', 'zf_wf', 'rzf' or 'joint', got {precoder!r}")
    if precoder == "zf_wf" and K > M:
        raise ValueError(f"users: precoder='zf_wf' needs K <= M, got K={K} > M={M}; use precoder='joint' or 'rzf'")
    B = problem.batch_size
    first = initial_phases(problem, phases, phase_init)
    if restarts > 1:
        extra = initial_phases(problem, None, "random", batch=B * (restarts - 1))
        theta0 = [torch.cat([a, b]) for a, b in zip(first, extra)]
    else:
        theta0 = first
    prob = problem.repeat(restarts)
    angles = [t.angle().detach().clone().requires_grad_(True) for t in theta0]
    params = list(angles)
    X = None
    if precoder == "joint":
        with torch.no_grad():
            X0 = closed_form_precoder(prob.h_eff(theta0), 1.0, 1.0)
        X = torch.view_as_real(X0).clone().requires_grad_(True)
        params.append(X)
    opt = torch.optim.Adam(params, lr=lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=lr_decay)

    def evaluate():
        theta = [torch.polar(torch.ones_like(a), a) for a in angles]
        h = prob.h_eff(theta)
        F = _precoder(precoder, h, None if X is None else torch.view_as_complex(X))
        return sum_rate(h, F, 1.0), theta, F

    with torch.no_grad():
        rate, theta, F = evaluate()
    best_rate = rate.detach().clone()
    best_theta = [t.detach().clone() for t in theta]
    best_F = F.detach().clone()
    history = [best_of_restarts(best_rate, restarts)[0]]
    stall, it = 0, 0
    for it in range(1, max_iters + 1):
        opt.zero_grad(set_to_none=True)
        rate, theta, F = evaluate()
        (-rate.sum()).backward()
        opt.step()
        sched.step()
        with torch.no_grad():
            rate, theta, F = evaluate()
            better = rate > best_rate
            gain = float(((rate - best_rate).clamp_min(0) / best_rate.abs().clamp_min(1.0)).max())
            best_rate = torch.where(better, rate, best_rate)
            best_theta = [torch.where(better.unsqueeze(-1), t, b) for t, b in zip(theta, best_theta)]
            best_F = torch.where(better.view(-1, 1, 1), F, best_F)
            history.append(best_of_restarts(best_rate, restarts)[0])
        stall = stall + 1 if gain < tol else 0
        if stall >= patience:
            break
    _, idx = best_of_restarts(best_rate, restarts)
    theta = [select_restart(t, idx, restarts) for t in best_theta]
    F = select_restart(best_F, idx, restarts)
    polish = 0
    if polish_iters > 0:
        h = problem.h_eff(theta)
        F_pol, hist = wmmse(h, 1.0, 1.0, F0=F, max_iters=polish_iters)
        polish = hist.shape[0] - 1
        keep = hist[-1] >= hist[0]
        F = torch.where(keep.view(-1, 1, 1), F_pol, F)
        history.append(torch.maximum(hist[-1], hist[0]))
    return {
        "F": F,
        "phases": theta,
        "history": torch.stack(history),
        "iterations": it,
        "info": {"restarts": restarts, "precoder": precoder, "polish_iterations": polish},
    }
