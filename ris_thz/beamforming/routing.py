"""Beam routing over a RIS network: which RISs serve each user, in which order, with which phases.

A route of user k is a simple path BS -> r_1 -> ... -> r_L -> k through RISs that see each other (L <= the
network's ``max_bounces``; L = 0: the direct link only). Every link l of the graph is summarised by its dominant
singular triplet H_l ~ sigma_l u_l v_l^H (a user link g_{k,r}^T: sigma = ||g_{k,r}||, v^H = g_{k,r}^T / sigma),
its *gain* sigma_l^2: the largest power any beam can carry through it.

* Route gain and phases (Mei & Zhang, "Cooperative beam routing for multi-IRS aided communication", IEEE WCL
  2021, eqs. (5)-(8)): with RIS r_l's phases aligning the incoming beam u_{l} to the outgoing v_{l+1},
  theta_{r_l, n} = exp(-j (arg v_{l+1, n} + arg u_{l, n})) (:func:`route_phases`), the route carries
  prod_l sigma_l^2 (times prod_l |sum_n |v_{l+1,n}| |u_{l,n}||^2 <= 1, which is 1 for rank-one links with
  equal element amplitudes, their far-field LoS model). Maximising the product is a shortest path on the weights
  -log sigma_l^2 >= 0 (passive RIS-RIS links have sigma < 1), solved exactly by :func:`best_routes` (dynamic
  programming over the hop count; with non-negative weights, or in a graph without cycles such as a chain, the
  best walk is a simple path).
* Multi-user (Mei & Zhang, "Multi-beam multi-hop routing for intelligent reflecting surfaces aided massive MIMO",
  IEEE TWC 2022, path-separation constraint): every RIS serves at most one user's route. ``route`` takes the
  ``candidates`` best simple paths of every user (k-shortest by the same weights), assigns them greedily,
  strongest user first, each user its best candidate whose RISs are still free (else the direct link), sets the
  closed-form phases and refines phases and precoder jointly on the exact network model
  (:func:`ris_thz.system.network_channel`) by the manifold ascent of :mod:`.rcg` from that point.
  ``route_exhaustive`` is its reference: every path-separated assignment of simple paths, each scored by the
  exact sum rate at its closed-form phases with the RZF precoder, the best ``refine_top`` refined the same way.

RISs on no route keep theta = 1. Every solver reports ``info["routes"]`` [B, K, L_max] (the RIS indices of each
user's route from the BS side, -1 padded) and ``info["hops"]`` [B, K].
"""

from __future__ import annotations

import functools
import itertools
import math

import torch

from ..channel.network import chain_links
from ..system import project_unit_modulus, sum_rate
from .base import Problem, register_solver, rzf_normalised
from .rcg import riemannian_ascent
from .wmmse import wmmse

Tensor = torch.Tensor
# evaluate's default schemes on scenario.kind=network (route_exhaustive, the reference, is for small graphs only)
NETWORK_DEFAULT_SCHEMES = ("wmmse_no_ris", "fixed_chain", "route_single", "route")


def _links(problem: Problem):
    """The problem's RIS graph (a chain's H, g as a graph when it has no network)."""
    if problem.network is not None:
        return problem.network
    return chain_links(problem.H, problem.g)


def _without_ris(problem: Problem) -> dict:
    """No RIS at all (I = 0): every user on its direct link, the WMMSE precoder from RZF."""
    w = problem.w
    F, _ = wmmse(w, 1.0, 1.0, F0=rzf_normalised(w))
    routes = torch.full((*w.shape[:2], 0), -1, dtype=torch.long, device=w.device)
    return {"F": F, "phases": [], "history": None, "iterations": 0, "info": _route_info(routes)}


def _has_cycle(ris_links, num_ris: int) -> bool:
    """Whether the directed RIS graph (links s -> r) has a cycle: some RIS reaches itself."""
    adj = torch.zeros(num_ris, num_ris, dtype=torch.bool)
    for r, s in ris_links:
        adj[s, r] = True
    reach = adj.clone()
    for _ in range(num_ris):
        reach = reach | ((reach.double() @ adj.double()) > 0)
    return bool(reach.diagonal().any())


class LinkGains:
    """Dominant singular triplets of every link, as dense tensors over the R RISs (one element count N).

    ``log_bs`` [B, R], ``log_ris`` [B, R, R] (entry (r, s): link s -> r), ``log_users`` [B, K, R]: log sigma^2,
    -inf for a link that does not exist; ``u_bs`` [B, R, N] and ``u_ris`` [B, R, R, N] the receive-side vectors,
    ``v_ris`` [B, R, R, N] and ``v_users`` [B, K, R, N] the transmit-side rows v^H."""

    def __init__(self, links, batch: int, users: int, dtype, device):
        sizes = set(links.ris_elements)
        if len(sizes) != 1:
            raise ValueError(f"routing: every RIS needs the same element count, got {links.ris_elements}")
        R, N, B, K = links.num_ris, sizes.pop(), batch, users
        real = torch.empty((), dtype=dtype).real.dtype
        ninf = lambda *s: torch.full(s, -math.inf, dtype=real, device=device)  # noqa: E731
        ones = lambda *s: torch.ones(s, dtype=dtype, device=device)  # noqa: E731
        self.log_bs, self.u_bs = ninf(B, R), ones(B, R, N)
        self.log_ris, self.u_ris, self.v_ris = ninf(B, R, R), ones(B, R, R, N), ones(B, R, R, N)
        self.log_users, self.v_users = ninf(B, K, R), ones(B, K, R, N)
        for r, T in links.bs.items():
            U, S, Vh = torch.linalg.svd(T, full_matrices=False)
            self.log_bs[:, r] = (S[:, 0].square()).log()
            self.u_bs[:, r] = U[:, :, 0]
        for (r, s), H in links.ris.items():
            U, S, Vh = torch.linalg.svd(H, full_matrices=False)
            self.log_ris[:, r, s] = (S[:, 0].square()).log()
            self.u_ris[:, r, s] = U[:, :, 0]
            self.v_ris[:, r, s] = Vh[:, 0, :]
        for r, G in links.users.items():
            power = G.abs().square().sum(-1)  # [B, K]
            self.log_users[:, :, r] = power.log()
            self.v_users[:, :, r] = G / power.sqrt().clamp_min(torch.finfo(real).tiny).unsqueeze(-1).to(dtype)
        if bool((self.log_ris > 0).any()) and _has_cycle(links.ris, R):
            raise ValueError("routing: a RIS-RIS link has gain sigma^2 > 1 (an active link) in a graph with cycles; "
                             "the shortest-path optimum needs passive links there")
        self.num_ris, self.max_bounces = R, int(links.max_bounces)


def best_routes(gains: LinkGains) -> tuple[Tensor, Tensor]:
    """Every user's best route (largest product of link gains, module doc) by dynamic programming over the hop
    count: best[l][r] = max_s best[l - 1][s] + log sigma^2_{s -> r}, with back pointers. Returns (routes
    [B, K, L_max] RIS indices from the BS side, -1 padded; log route gain [B, K], -inf where no route exists)."""
    B, K, R = gains.log_users.shape
    L = gains.max_bounces
    best = gains.log_bs.unsqueeze(1).expand(B, K, R)  # walks of one RIS ending at r
    back = []
    best_val = torch.full((B, K), -math.inf, dtype=best.dtype, device=best.device)
    best_len = torch.full((B, K), -1, dtype=torch.long, device=best.device)
    best_end = torch.zeros((B, K), dtype=torch.long, device=best.device)
    for j in range(L):
        if j:
            step, arg = (best.unsqueeze(-2) + gains.log_ris.unsqueeze(1)).max(-1)  # [B, K, r] over s
            best = step
            back.append(arg)
        value, end = (best + gains.log_users).max(-1)
        better = value > best_val
        best_val = torch.where(better, value, best_val)
        best_len = torch.where(better, torch.full_like(best_len, j), best_len)
        best_end = torch.where(better, end, best_end)
    routes = torch.full((B, K, L), -1, dtype=torch.long, device=best.device)
    cur = best_end.clone()
    for j in reversed(range(L)):
        cur = torch.where(best_len == j, best_end, cur)
        active = best_len >= j
        routes[..., j] = torch.where(active, cur, routes[..., j])
        if j:
            prev = back[j - 1].gather(-1, cur.unsqueeze(-1)).squeeze(-1)
            cur = torch.where(active, prev, cur)
    return routes, best_val


@functools.lru_cache(maxsize=32)
def simple_paths(num_ris: int, max_len: int) -> tuple[tuple[int, ...], ...]:
    """Every simple path of 1 .. ``max_len`` distinct RISs (ordered tuples), shortest first."""
    return tuple(p for n in range(1, max_len + 1) for p in itertools.permutations(range(num_ris), n))


def _path_table(paths, L: int, device) -> Tensor:
    """[P, L] RIS indices of ``paths``, -1 padded."""
    table = torch.full((len(paths), L), -1, dtype=torch.long, device=device)
    for i, p in enumerate(paths):
        table[i, : len(p)] = torch.tensor(p, dtype=torch.long)
    return table


def path_gains(gains: LinkGains, table: Tensor) -> Tensor:
    """log route gain [B, K, P] of every path of ``table`` [P, L] for every user (-inf where a link is missing)."""
    first = table[:, 0]
    value = gains.log_bs[:, first].unsqueeze(1)  # [B, 1, P]
    last = first
    for j in range(1, table.shape[1]):
        node = table[:, j]
        on = node >= 0
        hop = gains.log_ris[:, node.clamp_min(0), last]  # [B, P]
        value = value + torch.where(on, hop, torch.zeros_like(hop)).unsqueeze(1)
        last = torch.where(on, node, last)
    return value + gains.log_users[:, :, last]  # [B, K, P]


def route_phases(gains: LinkGains, routes: Tensor) -> Tensor:
    """Closed-form phases along ``routes`` [B, K, X, L] (module doc, Mei & Zhang 2021): [B, K, X, L, N], at
    position l the phases of RIS routes[..., l] aligning its incoming beam to its outgoing one (ones at padding)."""
    B, K, X, L = routes.shape
    b = torch.arange(B, device=routes.device).view(B, 1, 1)
    k = torch.arange(K, device=routes.device).view(1, K, 1)
    out = []
    for j in range(L):
        r = routes[..., j].clamp_min(0)
        if j == 0:
            u_in = gains.u_bs[b, r]
        else:
            u_in = gains.u_ris[b, r, routes[..., j - 1].clamp_min(0)]
        nxt = routes[..., j + 1] if j + 1 < L else torch.full_like(r, -1)
        v_out = torch.where((nxt < 0).unsqueeze(-1), gains.v_users[b, k, r], gains.v_ris[b, nxt.clamp_min(0), r])
        theta = project_unit_modulus((torch.sgn(v_out) * torch.sgn(u_in)).conj())
        out.append(torch.where((routes[..., j] >= 0).unsqueeze(-1), theta, torch.ones_like(theta)))
    return torch.stack(out, dim=-2)


def assemble_phases(routes: Tensor, theta: Tensor, num_ris: int, order: Tensor | None = None) -> list[Tensor]:
    """Per-RIS phases [B, N] from every user's route ``routes`` [B, K, L] and its phases ``theta`` [B, K, L, N]:
    RIS r takes the phases of the route through it, theta = 1 if none; where routes share a RIS, the user first
    in ``order`` [B, K] (default user 0 first) keeps it."""
    B, K, L, N = theta.shape
    rows = torch.arange(B, device=routes.device)
    table = torch.ones(B, num_ris + 1, N, dtype=theta.dtype, device=theta.device)  # slot R: padding
    order = torch.arange(K, device=routes.device).expand(B, K) if order is None else order
    for j in reversed(range(K)):  # the first user in order writes last
        user = order[:, j]
        for pos in range(L):
            r = routes[rows, user, pos]
            table[rows, torch.where(r >= 0, r, torch.full_like(r, num_ris))] = theta[rows, user, pos]
    return [table[:, r] for r in range(num_ris)]


def _route_info(routes: Tensor, gain: Tensor | None = None) -> dict:
    info = {"routes": routes, "hops": (routes >= 0).sum(-1)}
    if gain is not None:
        info["log_route_gain"] = gain
    return info


def _cophase_last(problem: Problem, phases: list[Tensor], routes: Tensor) -> list[Tensor]:
    """One user (K = 1): the last RIS of the route turned by the common phase exp(j phi) that adds its signal
    in phase with everything else the user receives: h(phi) = c + exp(j phi) d is linear in that RIS's phases
    (walks that visit it once: every walk for max_bounces <= 2), so exp(j phi) = sgn(d^H c) maximises ||h||^2."""
    last = routes[:, 0].gather(-1, ((routes[:, 0] >= 0).sum(-1) - 1).clamp_min(0).unsqueeze(-1)).squeeze(-1)
    has = routes[:, 0, 0] >= 0
    h = problem.h_eff(phases)
    for r in range(problem.num_hops):
        pick = has & (last == r)
        if not bool(pick.any()):
            continue
        off = [t if i != r else torch.zeros_like(t) for i, t in enumerate(phases)]
        c = problem.h_eff(off)
        d = h - c
        turn = torch.sgn((d.conj() * c).sum((-2, -1)))  # exp(j phi) = sgn(d^H c)
        turn = torch.where(turn == 0, torch.ones_like(turn), turn)
        phases = [torch.where(pick.unsqueeze(-1), t * turn.unsqueeze(-1), t) if i == r else t
                  for i, t in enumerate(phases)]
    return phases


@register_solver("route_single", network=True)
def route_single(problem: Problem) -> dict:
    """Mei & Zhang's single-user beam routing (module doc): every user's best route (shortest path on
    -log link gains), closed-form phases along it; K = 1: the route's last RIS co-phased with the rest of the
    user's signal and MRT (the optimum of the route model); K > 1: where routes share a RIS the user of the
    larger route gain keeps it, precoder RZF (no joint design: see ``route``)."""
    if problem.num_hops == 0:
        return _without_ris(problem)
    gains = LinkGains(_links(problem), problem.batch_size, problem.num_users, problem.w.dtype, problem.w.device)
    routes, gain = best_routes(gains)
    theta = route_phases(gains, routes.unsqueeze(2)).squeeze(2)
    order = gain.argsort(-1, descending=True)
    phases = assemble_phases(routes, theta, gains.num_ris, order)
    if problem.num_users == 1:
        phases = _cophase_last(problem, phases, routes)
    h = problem.h_eff(phases)
    return {"F": rzf_normalised(h), "phases": phases, "history": None, "iterations": 0,
            "info": _route_info(routes, gain)}


POLISH_ITERS = 200  # WMMSE iterations after the ascent (the ascent's own polish is 50)


def _refine(problem: Problem, phases: list[Tensor], iters: int, precoder: str, tol: float = 1e-6,
            patience: int = 50, polish_iters: int = POLISH_ITERS, ascent_polish: int = 50, lr: float = 0.1,
            polish_tol: float = 1e-6) -> dict:
    """Joint refinement of phases and precoder on the exact model from ``phases`` (:func:`.rcg.riemannian_ascent`,
    one start, never below it; it stops after ``patience`` iterations in which no channel gains more than ``tol``
    relative), then the precoder polished by WMMSE to convergence (at most ``polish_iters``). No theta = 1 floor:
    its ZF precoder is singular where a user receives nothing (a user behind an obstacle whom no RIS reaches),
    which RZF is not."""
    out = riemannian_ascent(problem, phases=phases, restarts=1, max_iters=int(iters), precoder=precoder,
                            theta_one_floor=False, tol=float(tol), patience=int(patience),
                            polish_iters=int(ascent_polish), lr=float(lr))
    h = problem.h_eff(out["phases"])
    F, history = wmmse(h, 1.0, 1.0, F0=out["F"], max_iters=int(polish_iters), tol=float(polish_tol))  # monotone
    better = history[-1] > history[0]
    out["F"] = torch.where(better.view(-1, 1, 1), F, out["F"])
    return out


def _check_options(candidates: int, refine_iters: int, **more) -> None:
    if int(candidates) < 1:
        raise ValueError(f"candidates: must be >= 1, got {candidates}")
    if int(refine_iters) < 0:
        raise ValueError(f"refine_iters: must be >= 0, got {refine_iters}")
    for key, value in more.items():  # route's convergence rule: refine_tol, refine_lr > 0; counts >= 0 (>= 1)
        lo = 1 if key == "refine_patience" else 0
        if key in ("refine_tol", "refine_lr", "polish_tol") and not (math.isfinite(float(value)) and float(value) > 0):
            raise ValueError(f"{key}: must be a finite number > 0, got {value}")
        if key not in ("refine_tol", "refine_lr", "polish_tol") and int(value) < lo:
            raise ValueError(f"{key}: must be an integer >= {lo}, got {value}")


# route's refinement: the ascent's convergence rule (a larger step, stopped when flat), the polish to convergence
ROUTE_REFINE = {"refine_tol": 1e-4, "refine_patience": 3, "refine_lr": 0.3, "ascent_polish": 0,
                "polish_iters": POLISH_ITERS, "polish_tol": 1e-6}


@register_solver("route", network=True)
def route(problem: Problem, candidates: int = 4, refine_iters: int = 100, refine_precoder: str = "rzf",
          refine_tol: float = ROUTE_REFINE["refine_tol"], refine_patience: int = ROUTE_REFINE["refine_patience"],
          refine_lr: float = ROUTE_REFINE["refine_lr"], polish_iters: int = ROUTE_REFINE["polish_iters"],
          ascent_polish: int = ROUTE_REFINE["ascent_polish"], polish_tol: float = ROUTE_REFINE["polish_tol"]) -> dict:
    """Multi-user beam routing (module doc): the ``candidates`` best simple paths per user, a path-separated
    greedy assignment (strongest user first), closed-form phases, then the joint manifold ascent (``refine_precoder``:
    rzf, the default, any K and users that receive nothing; joint; zf_wf; auto; :mod:`.rcg`) on the exact model
    with a convergence rule: at most ``refine_iters`` iterations of step ``refine_lr``, stopped once
    ``refine_patience`` iterations in a row raise no channel's sum rate by more than ``refine_tol`` (relative;
    ``ascent_polish``: WMMSE iterations inside the ascent, none by default), then the WMMSE polish of the precoder
    to convergence (relative gain < ``polish_tol``, at most ``polish_iters``). One start converges in ~20-45
    ascent iterations on small graphs, where ``route_exhaustive`` runs its fixed 100 (and 50 + 200 WMMSE) per
    assignment; the polish stays at convergence because cutting it costs ~2 % of the sum rate at N = 64
    (docs/beyond-the-paper.md, the RIS network section)."""
    if problem.num_hops == 0:
        return _without_ris(problem)
    _check_options(candidates, refine_iters, refine_tol=refine_tol, refine_patience=refine_patience,
                   refine_lr=refine_lr, polish_iters=polish_iters, ascent_polish=ascent_polish, polish_tol=polish_tol)
    gains = LinkGains(_links(problem), problem.batch_size, problem.num_users, problem.w.dtype, problem.w.device)
    B, K, R = gains.log_users.shape
    table = _path_table(simple_paths(R, gains.max_bounces), gains.max_bounces, problem.w.device)
    score = path_gains(gains, table)  # [B, K, P]
    C = min(int(candidates), table.shape[0])
    cand_gain, cand = score.topk(C, dim=-1)  # [B, K, C]
    order = cand_gain[..., 0].argsort(-1, descending=True)
    rows = torch.arange(B, device=cand.device)
    used = torch.zeros(B, R + 1, dtype=torch.bool, device=cand.device)  # slot R: padding
    chosen = torch.full((B, K), -1, dtype=torch.long, device=cand.device)
    for j in range(K):
        user = order[:, j]
        for c in range(C):
            p = cand[rows, user, c]
            nodes = table[p]
            nodes = torch.where(nodes >= 0, nodes, torch.full_like(nodes, R))
            conflict = (used.gather(1, nodes) & (nodes < R)).any(-1)
            free = ~conflict & torch.isfinite(cand_gain[rows, user, c]) & (chosen[rows, user] < 0)
            chosen[rows, user] = torch.where(free, p, chosen[rows, user])
            used = used | (torch.zeros_like(used).scatter_(1, nodes, free.unsqueeze(-1).expand_as(nodes)))
            used[:, R] = False
    routes = torch.where((chosen >= 0).unsqueeze(-1), table[chosen.clamp_min(0)], torch.full_like(table[:1], -1))
    theta = route_phases(gains, routes.unsqueeze(2)).squeeze(2)
    phases = assemble_phases(routes, theta, R)
    out = _refine(problem, phases, refine_iters, refine_precoder, refine_tol, refine_patience, polish_iters,
                  ascent_polish, refine_lr, polish_tol)
    out["info"] = dict(out["info"], **_route_info(routes), candidates=C)
    return out


@functools.lru_cache(maxsize=32)
def path_separated_assignments(num_ris: int, max_len: int, users: int) -> tuple[tuple[int, ...], ...]:
    """Every assignment of a simple path (index into :func:`simple_paths`) or the direct link (index P) to each
    of ``users`` users such that no RIS serves two users."""
    paths = simple_paths(num_ris, max_len)
    masks = [sum(1 << r for r in p) for p in paths]
    direct = len(paths)
    out = []

    def extend(prefix, used):
        if len(prefix) == users:
            out.append(tuple(prefix))
            return
        extend(prefix + [direct], used)
        for i, m in enumerate(masks):
            if not m & used:
                extend(prefix + [i], used | m)

    extend([], 0)
    return tuple(out)


MAX_ASSIGNMENTS = 20_000  # route_exhaustive refuses larger enumerations (R, max_bounces, K too large)


def _assignment_starts(problem: Problem, gains: LinkGains, table_ext: Tensor, theta_all: Tensor, a: Tensor):
    """Routes [B * n, K, L] and phases (R x [B * n, N]) of the assignments ``a`` [n, K] for every channel, row
    b * n + j (as :meth:`Problem.repeat_interleave`)."""
    B, K = gains.log_users.shape[:2]
    n, L = a.shape[0], table_ext.shape[1]
    routes = table_ext[a].unsqueeze(0).expand(B, n, K, L).reshape(B * n, K, L)
    theta = theta_all[:, torch.arange(K, device=a.device).unsqueeze(0), a]  # [B, n, K, L, N]
    return routes, assemble_phases(routes, theta.reshape(B * n, K, L, -1), gains.num_ris)


@register_solver("route_exhaustive", network=True)
def route_exhaustive(problem: Problem, refine_iters: int = 100, refine_precoder: str = "rzf", refine_top: int = 0,
                     chunk: int = 64) -> dict:
    """The reference of the routing solvers (module doc). K = 1: every simple path scored by its route gain (the
    problem ``route_single`` solves; its brute-force twin), closed-form phases, co-phased, MRT. K > 1: every
    path-separated assignment of simple paths (:func:`path_separated_assignments`), each from its closed-form
    phases refined as in ``route`` (``refine_top`` = 0, the default: all of them, ``chunk`` assignments per batch;
    ``refine_top`` = T > 0: only the T best by the exact sum rate at the closed-form phases with RZF), the best
    per channel kept. For small graphs: refused above :data:`MAX_ASSIGNMENTS` assignments."""
    if problem.num_hops == 0:
        return _without_ris(problem)
    _check_options(1, refine_iters)
    if int(refine_top) < 0:
        raise ValueError(f"refine_top: must be >= 0 (0 = refine every assignment), got {refine_top}")
    if int(chunk) < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")
    gains = LinkGains(_links(problem), problem.batch_size, problem.num_users, problem.w.dtype, problem.w.device)
    B, K, R = gains.log_users.shape
    L = gains.max_bounces
    paths = simple_paths(R, L)
    table = _path_table(paths, L, problem.w.device)
    if K == 1:
        gain, best = path_gains(gains, table).max(-1)
        routes = torch.where(torch.isfinite(gain).unsqueeze(-1), table[best], torch.full_like(table[best], -1))
        theta = route_phases(gains, routes.unsqueeze(2)).squeeze(2)
        phases = _cophase_last(problem, assemble_phases(routes, theta, R), routes)
        h = problem.h_eff(phases)
        return {"F": rzf_normalised(h), "phases": phases, "history": None, "iterations": 0,
                "info": dict(_route_info(routes, gain), assignments=len(paths))}
    assignments = path_separated_assignments(R, L, K)
    if len(assignments) > MAX_ASSIGNMENTS:
        raise ValueError(f"route_exhaustive: {len(assignments)} path-separated assignments for R={R}, "
                         f"max_bounces={L}, K={K} (> {MAX_ASSIGNMENTS}); use route")
    table_ext = torch.cat([table, torch.full_like(table[:1], -1)])  # index P: the direct link
    theta_all = route_phases(gains, table_ext.expand(B, K, *table_ext.shape))  # [B, K, P + 1, L, N]
    A = torch.tensor(assignments, dtype=torch.long, device=problem.w.device)  # [A, K]
    rows = torch.arange(B, device=A.device)
    if int(refine_top) > 0:  # screen every assignment at its closed-form phases, refine the best T
        top_rate, top_idx = None, None
        for start in range(0, A.shape[0], int(chunk)):
            a = A[start : start + int(chunk)]
            _, phases = _assignment_starts(problem, gains, table_ext, theta_all, a)
            h = problem.repeat_interleave(a.shape[0]).h_eff(phases)
            rate = sum_rate(h, rzf_normalised(h), 1.0).view(B, -1)
            idx = torch.arange(start, start + a.shape[0], device=A.device).expand(B, -1)
            if top_rate is not None:
                rate, idx = torch.cat([top_rate, rate], 1), torch.cat([top_idx, idx], 1)
            top_rate, pos = rate.topk(min(int(refine_top), rate.shape[1]), dim=-1)
            top_idx = idx.gather(1, pos)
        candidates = [A[top_idx[:, t]] for t in range(top_idx.shape[1])]  # T x [B, K]: one assignment per channel
    else:
        candidates = None
    best = None

    def keep(rate, F, phases, routes):  # rate [B, n]; F, phases, routes rows b * n + j
        nonlocal best
        j = rate.argmax(-1)
        pick = rows * rate.shape[1] + j
        new = (rate[rows, j], F[pick], [t[pick] for t in phases], routes[pick])
        if best is None:
            best = new
            return
        better = new[0] > best[0]
        sel = lambda x, y: torch.where(better.view(-1, *[1] * (x.ndim - 1)), x, y)  # noqa: E731
        best = (sel(new[0], best[0]), sel(new[1], best[1]), [sel(x, y) for x, y in zip(new[2], best[2])],
                sel(new[3], best[3]))

    iterations = 0
    if candidates is None:
        for start in range(0, A.shape[0], int(chunk)):
            a = A[start : start + int(chunk)]
            routes, phases = _assignment_starts(problem, gains, table_ext, theta_all, a)
            sub = problem.repeat_interleave(a.shape[0])
            out = _refine(sub, phases, refine_iters, refine_precoder)
            iterations = max(iterations, out["iterations"])
            keep(sum_rate(sub.h_eff(out["phases"]), out["F"], 1.0).view(B, -1), out["F"], out["phases"], routes)
    else:
        for a in candidates:  # [B, K]: per channel its own assignment
            routes = table_ext[a]  # [B, K, L]
            theta = theta_all[rows.view(B, 1), torch.arange(K, device=A.device).view(1, K), a]
            phases = assemble_phases(routes, theta, R)
            out = _refine(problem, phases, refine_iters, refine_precoder)
            iterations = max(iterations, out["iterations"])
            keep(sum_rate(problem.h_eff(out["phases"]), out["F"], 1.0).view(B, 1), out["F"], out["phases"], routes)
    _, F, phases, routes = best
    return {"F": F, "phases": phases, "history": None, "iterations": iterations,
            "info": dict(_route_info(routes), assignments=len(assignments),
                         refined=len(assignments) if candidates is None else len(candidates))}


@register_solver("fixed_chain", network=True)
def fixed_chain(problem: Problem, hops: int = 0, refine_iters: int = 100, refine_precoder: str = "rzf") -> dict:
    """The paper's fixed chain on a deployment, the baseline of the routers: every user served through one common
    chain BS -> r_1 -> ... -> r_I -> users, for every simple path of ``hops`` RISs whose links all exist
    (``hops`` = 0: every length up to the network's ``max_bounces``). Its phases start from the closed form of
    the path for the user it serves best and are refined with the precoder exactly as in ``route``, but on the
    chain's links alone (the paper's model); the result is scored on the exact network model (the RISs off the
    chain at theta = 1) and the best chain per channel kept."""
    if problem.num_hops == 0:
        return _without_ris(problem)
    if int(hops) < 0:
        raise ValueError(f"hops: must be >= 0 (0 = every chain length), got {hops}")
    _check_options(1, refine_iters)
    links = _links(problem)
    gains = LinkGains(links, problem.batch_size, problem.num_users, problem.w.dtype, problem.w.device)
    B, K, R = gains.log_users.shape
    L = gains.max_bounces
    lengths = [int(hops)] if int(hops) else list(range(1, L + 1))
    if max(lengths) > L:
        raise ValueError(f"hops: must be <= the network's max_bounces = {L}, got {hops}")
    paths = simple_paths(R, L)
    table = _path_table(paths, L, problem.w.device)
    score = path_gains(gains, table)  # [B, K, P]
    rows = torch.arange(B, device=problem.w.device)
    best = None
    for index, path in enumerate(paths):
        pairs = list(zip(path, path[1:]))
        if len(path) not in lengths or path[0] not in links.bs or path[-1] not in links.users or any(
                (b, a) not in links.ris for a, b in pairs):
            continue
        served = score[:, :, index].argmax(-1)  # the user the chain serves best
        theta = route_phases(gains, table[index].expand(B, K, 1, L))[rows, served, 0]  # [B, L, N]
        chain = Problem([links.bs[path[0]]] + [links.ris[(b, a)] for a, b in pairs], links.users[path[-1]],
                        problem.w, problem.generator, problem.hardware)
        out = _refine(chain, [theta[:, j] for j in range(len(path))], refine_iters, refine_precoder)
        phases = [torch.ones_like(problem.w[:, 0, :1]).expand(B, n).clone() for n in links.ris_elements]
        for r, t in zip(path, out["phases"]):
            phases[r] = t
        rate = sum_rate(problem.h_eff(phases), out["F"], 1.0)
        route_ = torch.full((B, K, L), -1, dtype=torch.long, device=rows.device)
        route_[..., : len(path)] = torch.tensor(path, dtype=torch.long, device=rows.device)
        if best is None:
            best = [rate, out["F"], phases, route_]
            continue
        better = rate > best[0]
        sel = lambda x, y: torch.where(better.view(-1, *[1] * (x.ndim - 1)), x, y)  # noqa: E731
        best = [sel(rate, best[0]), sel(out["F"], best[1]), [sel(x, y) for x, y in zip(phases, best[2])],
                sel(route_, best[3])]
    if best is None:
        raise ValueError("hops: no chain of that many RISs has all its links in this network (use route)")
    return {"F": best[1], "phases": best[2], "history": None, "iterations": int(refine_iters),
            "info": _route_info(best[3])}
