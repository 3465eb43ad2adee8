"""Alternating optimisation (AO) of the precoder and every hop's phases (the paper's AO benchmark for I = 1).

Block-coordinate descent on the WMMSE objective of Shi et al. 2011 (precoder block in closed form, see
:mod:`.wmmse`) and the closed-form phase blocks of Guo et al. 2020 / Wu & Zhang 2019 (see :mod:`.phases`),
cycling hop by hop for I >= 2 with the hop-linear form h_k^T = theta_i^T diag(l_k) R_i + w_k^T. One
iteration = WMMSE blocks (u, omega) -> F -> for each hop i: (u, omega) -> theta_i -> a line search along the
iteration's phase move. Every block is an exact minimiser, so the sum rate never decreases; as a guard against
floating-point round-off a phase update that lowers the sum rate is rejected per channel.

Line search (``extrapolate``): the phase block minimises the WMMSE surrogate with F held fixed, so its step is
far shorter than the step the sum rate (with F re-optimised) allows; near a plateau AO moves by ~1e-2 rad per
iteration along an unchanging direction and needs hundreds of iterations ("swamps", as in alternating least
squares; the line search is the remedy of Rajih, Comon & Harshman, SIAM J. Matrix Anal. Appl. 2008). After the
blocks, the points start * exp(j s d) along the angle move d of the iteration (made conjugate to the last one,
Polak-Ribiere+, the AO map as preconditioner as in De Sterck & Winlaw, Numer. Linear Algebra Appl. 2015) are
scored, s = sigma x {1/4, 1, 4}, each after one WMMSE precoder step, and the best is kept where it raises the sum
rate; sigma (>= 8) follows the accepted s (on a plateau it grows to hundreds, capped by ``max_extrapolation``)
and shrinks x4 on a failure. A problem whose search failed with sigma back at its minimum skips it for the next
1, 2, 4, 4, ... iterations, so where it does not pay (low SNR, a converged problem) it costs little.

The phase block is one Gauss-Seidel sweep over the elements (``phase_update="element"``, exact per element,
in the factored O(N K M) form of :func:`~.phases.factored_element_sweep`) or the all-elements-at-once
majorisation-minimisation step (``"mm"``).

Starts (:func:`~.base.multistart_phases`): start 0 is ``phases`` / ``phase_init``; the other ``restarts - 1``
are the best of a screened pool per channel (theta = 1, the K single-user alignment chains of
:mod:`.alignment`, ``screen * (restarts - 1)`` random draws; with non-ideal RIS hardware every candidate turned
by its best common phase rotation first), scored by the sum rate with the RZF precoder. The restarts run as an
extra batch dimension and are pruned by successive halving with a margin: at iterations ``prune_after`` x
(1, 2, 4, ...) at most (restarts / 1, 2, 4, ...) restarts of every channel go on, only those within
``prune_margin`` / (1, 2, 4, ...) of the channel's best (relative), until ``keep`` are left. The restart that
ends on top can trail by a few % for the first ~10 iterations (a restart next to a local optimum leads early
and stops there while others climb to a better one): one cut to the best at iteration 3 lost up to 4 % on small
random channels with a strong direct link (I = 2, M = 4), and the margin keeps such climbers.

Stopping (per problem, channel x restart): a problem retires when its sum rate rose by less than ``tol``
(relative, to max(|rate|, 1)) over the last ``patience`` iterations. The window, not the gain of each
iteration, is what is compared: on a plateau AO gains 1e-5 .. 1e-4 per iteration for ~10 iterations before it
climbs again (by 0.5 % and more), which a per-iteration test (``tol`` for 3 iterations in a row) read as
convergence. It also retires when it rose by less than tol / 100 over the last 3 iterations: flat to round-off
(no plateau measured was), which spares the converged problems at low SNR the rest of the window. Stopped
problems leave the working batch, so the slowest channel does not set the cost of the others. The best restart
of every channel is returned, and never anything below the closed-form precoder at theta = 1 (``zf_wf`` for
K <= M, else ``rzf``, what ``solve("zf_wf" | "rzf")`` gives): where that is better it is returned instead (a
last history row).

RIS hardware (``problem.hardware``): every start is what the RIS realises, the element step is exact over the
element's 2^b levels (times their practical amplitudes; :func:`~.phases.best_candidate_step`), so the iterates
stay on the feasible set and the rate still never decreases; the line-search points are realised by
:func:`ris_thz.system.feasible_phases` before they are scored. ``phase_update="mm"`` realises its step the same
way. Element steps cannot turn all phases together (with the practical amplitude a common rotation trades the
amplitudes of all elements at once), hence the rotated starts.
"""

from __future__ import annotations

import torch

from ..runtime import small_solve
from ..system import normalize_power, sum_rate
from .base import (Problem, best_of_restarts, multistart_phases, ones_phases, pooled_h_eff, rzf_normalised,
                   select_restart)
from .linear import closed_form_precoder
from .phases import factored_element_sweep, hop_factors, mm_step, wmmse_phase_quadratic
from .wmmse import wmmse_precoder_step

Tensor = torch.Tensor

STEP_FACTORS = (0.25, 1.0, 4.0)  # line-search multiples of the current scale sigma
MIN_STEP_SCALE = 8.0  # sigma >= 8: the smallest multiple tried is 2 (s = 1 is the blocks' own point)
FLAT_WINDOW, FLAT_TOLERANCE = 3, 0.01  # also retired: gain < tol / 100 over 3 iterations (module doc)
MAX_BACKOFF = 4  # iterations a problem skips the line search after failures (1, 2, 4, 4, ...)


def _blocks(h: Tensor, F: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """(u, omega, sum rate) at (h, F) of the normalised problem; omega = 1 + SINR, so rate = sum log2 omega.
    :func:`~.wmmse.mmse_receivers_and_weights` at unit noise and power, with |x|^2 as re^2 + im^2 (no sqrt)."""
    T = h @ F  # [n, K, K], entry (k, j) = h_k^T f_j
    gains = T.real.square() + T.imag.square()
    signal = torch.diagonal(T, dim1=-2, dim2=-1)
    total = gains.sum(-1) + (F.real.square() + F.imag.square()).sum(dim=(-2, -1)).unsqueeze(-1)
    u = signal / total.to(T.dtype)
    omega = total / (total - torch.diagonal(gains, dim1=-2, dim2=-1)).clamp_min(torch.finfo(total.dtype).tiny)
    return u, omega, torch.log2(omega).sum(-1)


def _precoder_step(h: Tensor, u: Tensor, omega: Tensor) -> Tensor:
    """:func:`~.wmmse.wmmse_precoder_step` on the normalised problem (unit noise and power), solved in the K x K
    form when K < M: with A = h^H and C = diag(omega |u|^2), (A C A^H + lam I_M)^{-1} A = A (C A^H A + lam I_K)^{-1}
    (push-through identity), the same F with a K x K instead of an M x M solve per problem."""
    K, M = h.shape[-2:]
    if K >= M:
        return wmmse_precoder_step(h, u, omega, 1.0, 1.0)
    c = omega * (u.real.square() + u.imag.square())  # [n, K]
    lam = c.sum(-1)  # (sigma^2 / P) sum_k c_k with sigma^2 = P = 1
    eye = torch.eye(K, dtype=h.dtype, device=h.device)
    lhs = c.unsqueeze(-1).to(h.dtype) * (h @ h.mH) + lam.view(-1, 1, 1).to(h.dtype) * eye
    return normalize_power(h.mH @ small_solve(lhs, torch.diag_embed(omega.to(h.dtype) * u)), 1.0)


def _where(mask: Tensor, new: Tensor, old: Tensor) -> Tensor:
    """Per-problem select: mask [B] picks rows of new [B, ...] over old."""
    return torch.where(mask.view(-1, *[1] * (new.ndim - 1)), new, old)


def theta_one_reference(problem: Problem) -> tuple[Tensor, Tensor, list[Tensor]]:
    """(sum rate [B], F, phases) of the closed-form precoder at theta = 1 on the normalised problem: the floor
    that ``ao`` and ``rcg`` never go below (the same F as ``solve("zf_wf")`` / ``solve("rzf")``)."""
    w = problem.w
    theta = ones_phases(problem.batch_size, problem.ris_elements, w.dtype, w.device)
    if not problem.hardware.is_ideal:  # theta = 1 is a level of every b-bit grid; its amplitude is beta(0)
        theta = problem.feasible(theta)
    h = problem.h_eff(theta)
    F = closed_form_precoder(h, 1.0, 1.0)
    return sum_rate(h, F, 1.0), F, theta


def keep_theta_one(problem: Problem, rate: Tensor, F: Tensor, theta: list[Tensor]):
    """(rate, F, theta) replaced by :func:`theta_one_reference` on every channel where that is better."""
    ref, F1, theta1 = theta_one_reference(problem)
    better = ref > rate
    return (torch.where(better, ref, rate), _where(better, F1, F),
            [_where(better, a, b) for a, b in zip(theta1, theta)])


def _line_search(prob: Problem, start: list[Tensor], direction: list[Tensor], F: Tensor, scale: Tensor,
                 largest: float):
    """The best of the points start * exp(j s direction) (every hop at once; ``direction`` I angle tensors
    [n, N_i]), s = scale x :data:`STEP_FACTORS` capped at ``largest``, each scored after one WMMSE precoder step
    from F. Returns (rate [n], phases, h, F, u, omega of the best point, its s [n])."""
    factors = torch.tensor(STEP_FACTORS, dtype=scale.dtype, device=scale.device)
    n, D = scale.shape[0], factors.shape[0]
    steps = (scale.unsqueeze(-1) * factors).clamp_max(largest)  # [n, D]
    cand = [torch.sgn(q).unsqueeze(1) * torch.polar(torch.ones_like(d).unsqueeze(1).expand(-1, D, -1),
                                                     steps.unsqueeze(-1) * d.unsqueeze(1))
            for q, d in zip(start, direction)]  # I x [n, D, N_i]
    if not prob.hardware.is_ideal:
        cand = prob.feasible(cand)
    h = pooled_h_eff(prob, cand).reshape(n * D, *prob.w.shape[1:])
    u, omega, _ = _blocks(h, F.repeat_interleave(D, 0))
    F_new = _precoder_step(h, u, omega)
    u, omega, rate = _blocks(h, F_new)
    best, j = rate.view(n, D).max(-1)
    rows = torch.arange(n, device=j.device)
    pick = rows * D + j
    return best, [c[rows, j] for c in cand], h[pick], F_new[pick], u[pick], omega[pick], steps[rows, j]


def _subproblem(prob: Problem, rows: Tensor) -> Problem:
    return Problem([h[rows] for h in prob.H], prob.g[rows], prob.w[rows], prob.generator, prob.hardware)


class _Working:
    """The problems (channel x restart) still iterating, as one batch; ``idx`` maps them to [R * B] rows."""

    def __init__(self, prob: Problem, idx: Tensor, **state):
        self.prob, self.idx = prob, idx
        self.__dict__.update(state)

    def take(self, mask: Tensor) -> "_Working":
        """The sub-batch where mask [n] is True (every per-problem tensor indexed alike)."""
        pick = lambda t: t[mask]  # noqa: E731
        state = {k: ([pick(t) for t in v] if isinstance(v, list) else pick(v))
                 for k, v in self.__dict__.items() if k not in ("prob", "idx")}
        return _Working(_subproblem(self.prob, mask), self.idx[mask], **state)


def _accelerate(run: "_Working", start: list[Tensor], largest: float) -> int:
    """The line search of one iteration (module doc) on the problems of ``run`` that are due, in place; returns
    how many took its point. ``start``: the phases at the start of the iteration."""
    move = [torch.angle(t * q.conj()) for t, q in zip(run.theta, start)]  # the blocks' angle move d
    dot = lambda a, b: sum((x * y).sum(-1) for x, y in zip(a, b))  # noqa: E731
    last = dot(run.move, run.move)
    beta = torch.where(last > 0, dot(move, [m - q for m, q in zip(move, run.move)])
                       / last.clamp_min(torch.finfo(last.dtype).tiny), torch.zeros_like(last)).clamp_min(0)
    run.move = move
    run.direction = [m + beta.unsqueeze(-1) * d for m, d in zip(move, run.direction)]  # Polak-Ribiere+
    due = (run.skip <= 0) & ~run.done
    run.skip = run.skip - 1
    rows = due.nonzero().squeeze(-1)
    if not rows.numel():
        return 0
    whole = rows.numel() == due.numel()
    take = (lambda t: t) if whole else (lambda t: t[rows])  # noqa: E731
    rate, cand, h, F, u, omega, step = _line_search(run.prob if whole else _subproblem(run.prob, rows),
                                                    [take(q) for q in start], [take(d) for d in run.direction],
                                                    take(run.F), take(run.scale), largest)
    ok = rate > take(run.rate)
    put = lambda old, new: old.index_put((rows,), new)  # noqa: E731
    keep = lambda old, new: put(old, _where(ok, new, take(old)))  # noqa: E731
    run.theta = [keep(t, c) for t, c in zip(run.theta, cand)]
    run.h, run.F, run.u, run.omega, run.rate = (keep(run.h, h), keep(run.F, F), keep(run.u, u),
                                                keep(run.omega, omega), keep(run.rate, rate))
    scale = torch.where(ok, step, take(run.scale) / 4).clamp(MIN_STEP_SCALE, max(MIN_STEP_SCALE, largest / 4))
    run.scale = put(run.scale, scale)
    # failed with the scale back at its minimum: skip the search for 1, 2, 4, 4, ... iterations
    wait = torch.where(ok | (scale > MIN_STEP_SCALE), torch.zeros_like(scale, dtype=torch.long),
                       (2 * take(run.wait)).clamp(1, MAX_BACKOFF))
    run.wait, run.skip = put(run.wait, wait), put(run.skip, wait)
    failed = torch.zeros_like(due).index_put((rows,), ~ok)  # a failed search restarts the conjugate direction
    run.direction = [torch.where(failed.unsqueeze(-1), m, d) for m, d in zip(move, run.direction)]
    return int(ok.sum())


def pruning_survivors(rate: Tensor, restarts: int, it: int, prune_after: int, keep: int,
                      margin: float) -> Tensor | None:
    """Which restarts go on after iteration ``it`` ([R * B] bool over ``rate`` [R * B], index r * B + b), or
    None where ``it`` is no pruning point. Points: ``prune_after`` x 2^j; there at most max(keep, restarts / 2^j)
    restarts of every channel survive, those within ``margin`` / 2^j of the channel's best (the best ``keep``
    always), and once that cap reaches ``keep`` the best ``keep`` (module doc)."""
    if prune_after <= 0 or restarts <= keep or it % prune_after:
        return None
    m = it // prune_after
    if m & (m - 1):  # not a power of two
        return None
    j = m.bit_length() - 1
    if j and (restarts >> (j - 1)) <= keep:
        return None  # the previous point cut to `keep` already
    cap = max(keep, restarts >> j)
    v = rate.view(restarts, -1)
    ranks = v.argsort(0, descending=True).argsort(0)
    near = v >= v.max(0).values * (1 - margin / 2 ** j) if cap > keep else torch.zeros_like(ranks, dtype=torch.bool)
    return ((ranks < keep) | ((ranks < cap) & near)).view(-1)


def alternating_optimisation(
    problem: Problem,
    *,
    phases=None,
    phase_init: str = "random",
    restarts: int = 8,
    screen: int = 16,
    align_rounds: int = 3,
    scorer: str = "rzf",
    rotations: int = 16,
    prune_after: int = 3,
    keep: int = 1,
    prune_margin: float = 0.08,
    max_iters: int = 600,
    tol: float = 1e-4,
    patience: int = 10,
    phase_update: str = "auto",
    sweeps: int = 1,
    extrapolate: bool = True,
    max_extrapolation: float = 1024.0,
    theta_one_floor: bool = True,
) -> dict:
    """AO on a normalised problem (unit noise and power). See :func:`ris_thz.beamforming.solve` for the
    options; returns the solver dict (F, phases, history [T, B] best-restart sum rate, iterations, info).

    ``align_rounds`` = 0 leaves the alignment chains out of the screened pool; ``prune_after`` = 0 never
    prunes (every restart runs until it converges); ``keep`` restarts per channel survive the pruning,
    ``prune_margin`` is its first relative margin (0: the first cut keeps only the best ``keep``);
    ``patience`` is the stopping window in iterations (``tol`` = 0: exactly ``max_iters`` iterations);
    ``extrapolate`` = False leaves the line search out, ``max_extrapolation`` caps its multiple of the
    iteration's move; ``rotations``: common phase rotations tried per start on non-ideal hardware (1 = none);
    ``theta_one_floor`` = False returns what the iterations reached even below theta = 1 (what k iterations from a
    given start are worth, :func:`ris_thz.evaluation.summary.refinement`)."""
    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts}")
    if max_iters < 0:
        raise ValueError(f"max_iters: must be >= 0, got {max_iters}")
    if keep < 1:
        raise ValueError(f"keep: must be >= 1, got {keep}")
    if prune_after < 0:
        raise ValueError(f"prune_after: must be >= 0, got {prune_after}")
    if not 0 <= prune_margin < 1:
        raise ValueError(f"prune_margin: must be in [0, 1), got {prune_margin}")
    if patience < 1:
        raise ValueError(f"patience: must be >= 1, got {patience}")
    if not max_extrapolation > 0:
        raise ValueError(f"max_extrapolation: must be > 0, got {max_extrapolation}")
    if phase_update not in ("auto", "element", "mm"):
        raise ValueError(f"phase_update: expected 'auto', 'element' or 'mm', got {phase_update!r}")
    mode = "element" if phase_update == "auto" else phase_update
    hw = None if problem.hardware.is_ideal else problem.hardware
    B = problem.batch_size
    theta = multistart_phases(problem, phases, phase_init, restarts, screen, align_rounds=align_rounds,
                              scorer=scorer, rotations=rotations)
    prob = problem.repeat(restarts)

    h = prob.h_eff(theta)
    F = rzf_normalised(h) if problem.num_users > problem.num_antennas else closed_form_precoder(h, 1.0, 1.0)
    u, omega, rate = _blocks(h, F)
    history = [best_of_restarts(rate, restarts)[0]]
    # Results of every problem (row r * B + b); a problem's row is written when it stops (then it is final).
    out_theta, out_F, out_rate = [t.clone() for t in theta], F.clone(), rate.clone()
    live = rate.clone()  # current rate of every problem, for the history
    zero = [torch.zeros_like(t.real) for t in theta]
    n0 = rate.shape[0]
    run = _Working(prob, torch.arange(n0, device=rate.device), theta=theta, h=h, F=F, u=u, omega=omega,
                   rate=rate, window=rate.unsqueeze(-1).repeat(1, patience),
                   scale=torch.full_like(rate, MIN_STEP_SCALE), move=zero, direction=zero,
                   wait=torch.zeros(n0, dtype=torch.long, device=rate.device),
                   skip=torch.zeros(n0, dtype=torch.long, device=rate.device),
                   done=torch.zeros(n0, dtype=torch.bool, device=rate.device))
    rejected, accepted_steps, problem_iters, it = 0, 0, 0, 0

    def retire(run: _Working, mask: Tensor) -> None:
        rows = run.idx[mask]
        for o, t in zip(out_theta, run.theta):
            o[rows] = t[mask]
        out_F[rows] = run.F[mask]
        out_rate[rows] = run.rate[mask]

    for it in range(1, max_iters + 1):
        p, w = run.prob, run.prob.w
        start_rate, start_theta = run.rate, [t.clone() for t in run.theta]
        run.F = _precoder_step(run.h, run.u, run.omega)
        run.u, run.omega, run.rate = _blocks(run.h, run.F)
        for i in range(p.num_hops):
            R, L = hop_factors(p.H, p.g, run.theta, i)
            if mode == "element":
                new = factored_element_sweep(run.theta[i], run.h, R, L, run.F, run.u, run.omega, sweeps,
                                             hardware=hw)
            else:
                A, b = wmmse_phase_quadratic(R, L, w, run.F, run.u, run.omega)
                new = mm_step(run.theta[i], A, b, sweeps, hardware=hw)
            h_new = (L * new.unsqueeze(-2)) @ R + w  # hop-linear form: no full cascade needed
            u, omega, rate = _blocks(h_new, run.F)
            ok = rate >= run.rate
            rejected += int((~ok).sum())
            run.theta[i] = _where(ok, new, run.theta[i])
            run.h = _where(ok, h_new, run.h)
            run.u, run.omega, run.rate = _where(ok, u, run.u), _where(ok, omega, run.omega), _where(ok, rate, run.rate)
        if extrapolate and p.num_hops:
            accepted_steps += _accelerate(run, start_theta, max_extrapolation)
        problem_iters += int((~run.done).sum())
        going = ~run.done
        live[run.idx[going]] = run.rate[going]
        history.append(best_of_restarts(live, restarts)[0])
        # Per-problem stopping: relative gain over the last `patience` iterations below tol.
        slot = it % patience
        before = run.window[:, slot].clone()  # the rate `patience` iterations ago
        run.window[:, slot] = run.rate
        stop = ((run.rate - before) < tol * before.abs().clamp_min(1.0)) if it >= patience else torch.zeros_like(going)
        if it >= FLAT_WINDOW and patience > FLAT_WINDOW:  # flat to round-off: converged, whatever the window says
            recent = run.window[:, (it - FLAT_WINDOW) % patience]  # the rate FLAT_WINDOW iterations ago
            stop = stop | ((run.rate - recent) < FLAT_TOLERANCE * tol * recent.abs().clamp_min(1.0))
        survivors = pruning_survivors(live, restarts, it, prune_after, keep, prune_margin)
        if survivors is not None:
            stop = stop | ~survivors[run.idx]
        stop = stop & going
        retire(run, stop)  # a stopped problem's result is final now, whichever batch it shares
        run.done = run.done | stop
        n_done = int(run.done.sum())
        if n_done == run.done.numel():
            break
        if n_done * 8 >= run.done.numel():
            run = run.take(~run.done)  # compact only when it pays (every gather copies the channels)
    else:
        retire(run, ~run.done)
    best, idx = best_of_restarts(out_rate, restarts)
    F = select_restart(out_F, idx, restarts)
    theta = [select_restart(t, idx, restarts) for t in out_theta]
    if problem.num_hops and theta_one_floor:
        best, F, theta = keep_theta_one(problem, best, F, theta)
        history.append(torch.maximum(best, history[-1]))
    return {
        "F": F,
        "phases": theta,
        "history": torch.stack(history),
        "iterations": it,
        "info": {"restarts": restarts, "phase_update": mode, "rejected_phase_updates": rejected,
                 "accepted_extrapolations": accepted_steps,
                 "mean_iterations": problem_iters / max(1, restarts * B)},
    }
