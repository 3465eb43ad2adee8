"""The registered classical solvers (select by name through :func:`ris_thz.beamforming.solve`).

Each ``fn(problem, **options)`` works on the normalised :class:`~.base.Problem` (noise 1, power 1) and
returns ``{"F", "phases", "history", "iterations", "info"}``; :func:`~.base.solve` validates, times and
rescales. Fixed-phase precoders take ``phases=`` (list of I tensors [B, N_i] or [N_i]) or
``phase_init="ones" | "random"`` (default ``"ones"``, zero phase shift).
"""

from __future__ import annotations

import functools

import torch

from ..system import sum_rate
from .alignment import user_alignment
from .ao import alternating_optimisation
from .base import Problem, initial_phases, ones_phases, register_solver, rzf_normalised
from .linear import _require_zf_feasible, closed_form_name, mrt, rzf, zf, zf_water_filling
from .maxmin import maxmin_precoder
from .nullspace import method1_precoder
from .rcg import riemannian_ascent
from .wmmse import unrolled_iterations, unrolled_wmmse, wmmse

Tensor = torch.Tensor

_CLOSED_FORM = {
    "mrt": lambda h: mrt(h, 1.0),
    "zf": lambda h: zf(h, 1.0),
    "zf_wf": lambda h: zf_water_filling(h, 1.0, 1.0),
    "rzf": lambda h: rzf(h, 1.0, 1.0),
    "wmmse": lambda h: wmmse(h, 1.0, 1.0)[0],  # only for solver 'random'; the 'wmmse' solver has options
}


def is_fixed_phase_precoder(name: str) -> bool:
    """Whether random search (``solve("random", precoder=name)``) can pair phase draws with ``name``: a closed
    form (mrt, zf, zf_wf, rzf), the WMMSE solver or ``wmmse<T>`` (T unrolled steps)."""
    return name in _CLOSED_FORM or unrolled_iterations(name) is not None


def _fixed(F, theta, history=None, iterations=0, info=None) -> dict:
    return {"F": F, "phases": theta, "history": history, "iterations": iterations, "info": info or {}}


@register_solver("zf_no_ris")
def _zf_no_ris(problem: Problem) -> dict:
    """Paper benchmark 1 (Section V): full-digital ZF on the direct links w only (no RIS, I = 0).

    The channel used, and the one the reported ``sum_rate`` is evaluated on, is w alone (the RIS-less
    system). The returned phases are ones for the I RISs only so that every Beamformer has the same shape;
    they are not part of the design. Needs K <= M.
    """
    w = problem.w
    K, M = w.shape[-2:]
    if K > M:
        raise ValueError(
            f"users: zf_no_ris needs K <= M, got K={K} > M={M}; use 'rzf' or 'wmmse' (any K), or select at most "
            "M users"
        )
    if not bool((w != 0).any((-2, -1)).all()):
        raise ValueError("w: zf_no_ris needs a direct BS-user link, got w = 0 (e.g. scenario.direct_link=false, "
                         "where the RIS-less system has sum rate 0)")
    if not bool((w != 0).any(-1).all()):
        raise ValueError("w: zf_no_ris needs every user's direct link (zero forcing a user with w_k = 0 is "
                         "singular), got a blocked one; use wmmse_no_ris (any blockage)")
    F = zf(w, 1.0)
    theta = ones_phases(problem.batch_size, problem.ris_elements, w.dtype, w.device)
    out = _fixed(F, theta, info={"channel": "direct"})
    out["direct_only"] = True
    return out


@register_solver("wmmse_no_ris", network=True)
def _wmmse_no_ris(problem: Problem, max_iters: int = 200, tol: float = 1e-7) -> dict:
    """The RIS-less system with the strongest precoder: WMMSE (Shi et al. 2011) on the direct links w only, from
    RZF. Any K, and users without a direct link (w_k = 0, e.g. behind an obstacle of a RIS network) are allowed:
    they get rate 0 (a channel where every w_k = 0 gets F = 0)."""
    w = problem.w
    F0 = rzf_normalised(w)
    F, _ = wmmse(w, 1.0, 1.0, F0=F0, max_iters=max_iters, tol=tol)
    ok = torch.isfinite(F).all(-1).all(-1)
    F = torch.where(ok.view(-1, 1, 1), F, F0)
    out = _fixed(F, ones_phases(problem.batch_size, problem.ris_elements, w.dtype, w.device),
                 info={"channel": "direct"})
    out["direct_only"] = True
    return out


def _fixed_phase_solver(name: str):
    def fn(problem: Problem, phases=None, phase_init: str = "ones") -> dict:
        theta = initial_phases(problem, phases, phase_init)
        h = problem.h_eff(theta)
        if name in ("zf", "zf_wf"):
            _require_zf_feasible(h, name)
        return _fixed(_CLOSED_FORM[name](h), theta)

    fn.__name__ = f"_{name}"
    fn.__doc__ = f"{name} precoder for fixed phases (see ris_thz.beamforming.linear / wmmse)."
    return fn


for _name in ("mrt", "zf", "zf_wf", "rzf"):
    register_solver(_name)(_fixed_phase_solver(_name))


@register_solver("wmmse")
def _wmmse(problem: Problem, phases=None, phase_init: str = "ones", max_iters: int = 200, tol: float = 1e-7) -> dict:
    """WMMSE (Shi et al. 2011) for fixed phases, started from ZF water-filling (K <= M) or RZF."""
    theta = initial_phases(problem, phases, phase_init)
    h = problem.h_eff(theta)
    F, hist = wmmse(h, 1.0, 1.0, max_iters=max_iters, tol=tol)
    return _fixed(F, theta, hist, hist.shape[0] - 1)


@register_solver("method1")
def _method1(problem: Problem, phases=None, phase_init: str = "ones", power_allocation: str = "water_filling") -> dict:
    """Paper Method I: unit-modulus phases (zero phase or seeded random), SVD null-space ZF directions."""
    theta = initial_phases(problem, phases, phase_init)
    F = method1_precoder(problem.h_eff(theta), 1.0, 1.0, power_allocation)
    return _fixed(F, theta, info={"power_allocation": power_allocation})


@register_solver("method2")
def _method2(problem: Problem, phases=None, phase_init: str = "ones", max_iters: int = 200, tol: float = 1e-6) -> dict:
    """Paper Method II (Algorithm 3): max-min SINR precoder by uplink-downlink duality; any K."""
    theta = initial_phases(problem, phases, phase_init)
    F, gamma, it = maxmin_precoder(problem.h_eff(theta), 1.0, 1.0, max_iters, tol)
    return _fixed(F, theta, iterations=it, info={"min_sinr": gamma})


def _fixed_phase_name(precoder: str, K: int, M: int) -> str:
    """``precoder`` checked for pairing with given phases (``auto`` = zf_wf if K <= M, else rzf)."""
    if precoder == "auto":
        precoder = closed_form_name(K, M)
    if not is_fixed_phase_precoder(precoder):
        raise ValueError(f"precoder: expected 'auto', 'wmmse<T>' or one of {sorted(_CLOSED_FORM)}, got {precoder!r}")
    return precoder


def _best_candidate(problem: Problem, theta: list[Tensor], n: int, precoder: str):
    """Score ``n`` candidate phase sets per channel (``theta`` [B * n, N_i], index b * n + j) with ``precoder``;
    return (best rate [B], its F [B, M, K], its phases [B, N_i])."""
    B = problem.batch_size
    h = problem.repeat_interleave(n).h_eff(theta)
    if precoder in ("zf", "zf_wf"):
        _require_zf_feasible(h, precoder)
    steps = unrolled_iterations(precoder)
    F = unrolled_wmmse(h, steps) if steps is not None else _CLOSED_FORM[precoder](h)
    rate, j = sum_rate(h, F, 1.0).view(B, n).max(-1)
    pick = torch.arange(B, device=rate.device) * n + j
    return rate, F[pick], [t[pick] for t in theta]


@register_solver("random")
def _random(problem: Problem, precoder: str = "auto", tries: int = 1, chunk: int = 64) -> dict:
    """Random search: the best of ``tries`` uniformly random phase draws per channel, each with a fixed-phase
    precoder (``auto`` = zf_wf if K <= M, else rzf; ``wmmse<T>`` = T unrolled WMMSE steps). ``tries=1`` is the
    floor (one random draw); the reference for any best-of-T result (a learner's T evaluated actions must beat
    it at the same T).

    Draws come in chunks of ``chunk`` per channel (index b * n + j = draw j of channel b)."""
    precoder = _fixed_phase_name(precoder, problem.num_users, problem.num_antennas)
    if int(tries) < 1:
        raise ValueError(f"tries: must be >= 1, got {tries}")
    best_rate, best_F, best_theta = None, None, None
    for start in range(0, int(tries), int(chunk)):
        n = min(int(chunk), int(tries) - start)
        theta = initial_phases(problem.repeat_interleave(n), None, "random")
        rate, F, theta = _best_candidate(problem, theta, n, precoder)
        if best_rate is None:
            best_rate, best_F, best_theta = rate, F, theta
            continue
        better = rate > best_rate
        best_rate = torch.where(better, rate, best_rate)
        best_F = torch.where(better.view(-1, 1, 1), F, best_F)
        best_theta = [torch.where(better.view(-1, 1), a, b) for a, b in zip(theta, best_theta)]
    return _fixed(best_F, best_theta, info={"precoder": precoder, "tries": int(tries)})


@register_solver("align")
def _align(problem: Problem, rounds: int = 10, precoder: str = "wmmse", shortlist: int = 8) -> dict:
    """Single-user alignment, best of K (:mod:`.alignment`): for every user, ``rounds`` rounds of "MRT to the
    user, then align each hop to it" from theta = 1; the user whose phases give the best sum rate with
    ``precoder`` (default the WMMSE solver; ``wmmse<T>``, closed forms, ``auto``) wins.

    With the iterative ``wmmse`` and K > ``shortlist``, every chain is first screened with 3 unrolled WMMSE
    steps and only the best ``shortlist`` per channel are solved to convergence (the full solver on all K chains
    dominates the cost at K = 32); ``shortlist`` >= K (or 0) solves all K, the former rule."""
    if int(rounds) < 0:
        raise ValueError(f"rounds: must be >= 0, got {rounds}")
    if int(shortlist) < 0:
        raise ValueError(f"shortlist: must be >= 0 (0 = every chain with the full precoder), got {shortlist}")
    K = problem.num_users
    precoder = _fixed_phase_name(precoder, K, problem.num_antennas)
    chains, _ = user_alignment(problem.H, problem.g, problem.w, int(rounds), hardware=problem.hardware)
    theta = [c.reshape(-1, c.shape[-1]) for c in chains]  # index b * K + k, as repeat_interleave(K)
    n = K
    if precoder == "wmmse" and 0 < int(shortlist) < K:
        B = problem.batch_size
        h = problem.repeat_interleave(K).h_eff(theta)
        screen = sum_rate(h, unrolled_wmmse(h, 3), 1.0).view(B, K)
        top = screen.topk(int(shortlist), dim=-1).indices  # [B, s]
        rows = (torch.arange(B, device=top.device).unsqueeze(-1) * K + top).reshape(-1)
        theta, n = [t[rows] for t in theta], int(shortlist)
    _, F, theta = _best_candidate(problem, theta, n, precoder)
    return _fixed(F, theta, info={"precoder": precoder, "rounds": int(rounds), "shortlist": n})


# AO and the Riemannian reference take their options straight from their own signatures.
register_solver("ao")(alternating_optimisation)
register_solver("rcg")(riemannian_ascent)
# rcg, then 20 discrete AO sweeps from its quantised phases (= rcg for continuous ideal phases + AO polish)
register_solver("rcg_discrete")(functools.partial(riemannian_ascent, discrete_sweeps=20))

