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

Starts: start 0 is ``phases`` / ``phase_init``, the other ``restarts - 1`` the best of the screened pool of
:func:`~.base.multistart_phases` (theta = 1, the K single-user alignment chains, random draws, each turned by its
best common rotation on non-ideal hardware; the same pool as ``ao``). The best iterate of every channel (over
iterations and restarts) is kept, so the result is never below its best start. Optionally the precoder is
finally refined by WMMSE (monotone) at the best phases, and, as in ``ao``, the closed-form precoder at theta = 1
is returned wherever it is better (:func:`~.ao.keep_theta_one`).

RIS hardware (``problem.hardware``): the ascent is continuous in the angles (with the practical
amplitude beta(phi) inside the objective, differentiable), then the best phases are realised
(:func:`ris_thz.system.feasible_phases`: quantised to the 2^b levels) before the WMMSE polish, so the precoder
fits the phases the RIS applies. ``discrete_sweeps`` > 0 then runs that many discrete AO iterations
(:func:`~.ao.alternating_optimisation` from the quantised point, exact per-element steps over the levels) and
keeps the better per channel: ``solve("rcg")`` is "continuous, then quantise", ``solve("rcg_discrete")`` the
same followed by 20 discrete sweeps.
"""

from __future__ import annotations

import torch

from ..system import normalize_power, practical_amplitude, sum_rate
from .ao import alternating_optimisation, keep_theta_one
from .base import Problem, best_of_restarts, multistart_phases, select_restart
from .linear import closed_form_precoder, rzf, zf_water_filling
from .wmmse import wmmse

Tensor = torch.Tensor


def _precoder(mode: str, h: Tensor, X: Tensor | None) -> Tensor:
    if mode == "zf_wf":
        return zf_water_filling(h, 1.0, 1.0)
    if mode == "rzf":
        return rzf(h, 1.0, 1.0)
    return normalize_power(X, 1.0)


def _best_of(a: dict, b: dict) -> dict:
    """Per channel the better of two solver results (histories padded with their last row, then the maximum)."""
    better = b["history"][-1] > a["history"][-1]
    T = max(a["history"].shape[0], b["history"].shape[0])
    pad = lambda h: torch.cat([h, h[-1:].expand(T - h.shape[0], -1)])  # noqa: E731
    return {
        "F": torch.where(better.view(-1, 1, 1), b["F"], a["F"]),
        "phases": [torch.where(better.unsqueeze(-1), y, x) for x, y in zip(a["phases"], b["phases"])],
        "history": torch.maximum(pad(a["history"]), pad(b["history"])),
        "iterations": max(a["iterations"], b["iterations"]),
        "info": {"restarts": a["info"]["restarts"] + b["info"]["restarts"],
                 "precoder": f"{a['info']['precoder']}+{b['info']['precoder']}",
                 "polish_iterations": max(a["info"]["polish_iterations"], b["info"]["polish_iterations"]),
                 "won": {a["info"]["precoder"]: int((~better).sum()), b["info"]["precoder"]: int(better.sum())}},
    }


def riemannian_ascent(
    problem: Problem,
    *,
    phases=None,
    phase_init: str = "random",
    restarts: int = 8,
    screen: int = 16,
    align_rounds: int = 3,
    scorer: str = "rzf",
    rotations: int = 16,
    max_iters: int = 400,
    lr: float = 0.1,
    lr_decay: float = 0.995,
    tol: float = 1e-6,
    patience: int = 50,
    precoder: str = "auto",
    polish_iters: int = 50,
    theta_one_floor: bool = True,
    discrete_sweeps: int = 0,
) -> dict:
    """Manifold gradient ascent on a normalised problem; see the module doc and :func:`solve` options.

    ``precoder="auto"``: ``joint`` if K > M; for K <= M half of the restarts (rounded up) run with ``zf_wf`` and
    half with ``joint``, and the better result of every channel is kept. ZF water-filling is the stronger
    objective at high SNR (it removes the precoder from the search), but at low SNR, where the sum-rate optimum
    serves few users, it nulls users that get no power and steers the phases away from that optimum (measured
    on ``paper_aperture``, M = 8, K = 4, N = 64, I = 1: ``zf_wf`` 1.76 vs ``joint`` 2.01 bit/s/Hz)."""
    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts}")
    if max_iters < 0:
        raise ValueError(f"max_iters: must be >= 0, got {max_iters}")
    if int(discrete_sweeps) < 0:
        raise ValueError(f"discrete_sweeps: must be >= 0, got {discrete_sweeps}")
    if int(discrete_sweeps) > 0 and problem.num_hops > 0:
        return _discrete_refinement(problem, riemannian_ascent(
            problem, phases=phases, phase_init=phase_init, restarts=restarts, screen=screen,
            align_rounds=align_rounds, scorer=scorer, rotations=rotations, max_iters=max_iters, lr=lr,
            lr_decay=lr_decay, tol=tol, patience=patience, precoder=precoder, polish_iters=polish_iters,
            theta_one_floor=theta_one_floor),
            int(discrete_sweeps))
    K, M = problem.num_users, problem.num_antennas
    options = dict(phases=phases, phase_init=phase_init, screen=screen, align_rounds=align_rounds, scorer=scorer,
                   rotations=rotations, max_iters=max_iters, lr=lr, lr_decay=lr_decay, tol=tol, patience=patience,
                   polish_iters=polish_iters)
    if precoder == "auto" and K <= M and problem.num_hops > 0:
        half = (restarts + 1) // 2
        return _best_of(riemannian_ascent(problem, restarts=half, precoder="zf_wf", **options),
                        riemannian_ascent(problem, restarts=half, precoder="joint", **options))
    if precoder == "auto":
        precoder = "joint"
    if problem.num_hops == 0:  # no phases (I = 0): only the free precoder is left to optimise
        precoder = "joint"
    if precoder not in ("zf_wf", "rzf", "joint"):
        raise ValueError(f"precoder: expected 'auto', 'zf_wf', 'rzf' or 'joint', got {precoder!r}")
    if precoder == "zf_wf" and K > M:
        raise ValueError(f"users: precoder='zf_wf' needs K <= M, got K={K} > M={M}; use precoder='joint' or 'rzf'")
    theta0 = multistart_phases(problem, phases, phase_init, restarts, screen, align_rounds=align_rounds,
                               scorer=scorer, rotations=rotations)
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

    hw = problem.hardware
    practical = hw.amplitude == "practical"

    def evaluate():
        theta = [torch.polar(torch.ones_like(a), a) for a in angles]
        if practical:  # the phase-dependent amplitude is differentiable: optimise the practical objective
            theta = [t * practical_amplitude(a, hw.beta_min, hw.phi_rad, hw.alpha).to(t.dtype)
                     for t, a in zip(theta, angles)]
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
    if hw.phase_bits:  # continuous, then quantise: the polish below fits F to the phases the RIS realises
        theta = problem.feasible(theta)
        history.append(sum_rate(problem.h_eff(theta), F, 1.0))
    polish = 0
    if polish_iters > 0:
        h = problem.h_eff(theta)
        F_pol, hist = wmmse(h, 1.0, 1.0, F0=F, max_iters=polish_iters)
        polish = hist.shape[0] - 1
        keep = hist[-1] >= hist[0]
        F = torch.where(keep.view(-1, 1, 1), F_pol, F)
        history.append(torch.maximum(hist[-1], hist[0]))
    if problem.num_hops and theta_one_floor:  # False: what the ascent reached (see ao's option)
        best, F, theta = keep_theta_one(problem, history[-1], F, theta)
        history.append(best)
    return {
        "F": F,
        "phases": theta,
        "history": torch.stack(history),
        "iterations": it,
        "info": {"restarts": restarts, "precoder": precoder, "polish_iterations": polish},
    }


def _discrete_refinement(problem: Problem, result: dict, sweeps: int) -> dict:
    """``sweeps`` discrete AO iterations from the (quantised) ``result`` of the ascent; per channel the better of
    the two is kept (so never below ``rcg``). One restart, no theta = 1 floor (the ascent's result has it)."""
    refined = alternating_optimisation(problem, phases=result["phases"], restarts=1, max_iters=sweeps,
                                       theta_one_floor=False)
    base_rate = result["history"][-1]
    better = refined["history"][-1] > base_rate
    T = max(result["history"].shape[0], refined["history"].shape[0])
    pad = lambda h: torch.cat([h, h[-1:].expand(T - h.shape[0], -1)])  # noqa: E731
    info = dict(result["info"], discrete_sweeps=sweeps, discrete_improved=int(better.sum()))
    return {"F": torch.where(better.view(-1, 1, 1), refined["F"], result["F"]),
            "phases": [torch.where(better.unsqueeze(-1), b, a) for a, b in zip(result["phases"], refined["phases"])],
            "history": torch.cat([pad(result["history"]), torch.maximum(base_rate, refined["history"][-1])[None]]),
            "iterations": result["iterations"] + refined["iterations"], "info": info}
