"""A learned router for a RIS network (``scenario.kind=network``): a graph network over the RIS graph and the
users that outputs every RIS's phases, trained on the exact network sum rate like ``agent=sumrate``.

Input: the normalised problem of one channel batch (:func:`ris_thz.beamforming.base.normalise`: noise 1,
power 1), its links summarised by their dominant singular triplets H_l ~ sigma_l u_l v_l^H (the quantities
of Mei & Zhang's route model, as :class:`ris_thz.beamforming.routing.LinkGains` holds them), here from
:data:`POWER_ITERATIONS` power iterations (:func:`dominant_triplet`) instead of a full SVD: the THz links are
close to rank one, and the full SVD of every 64 x 64 RIS-RIS link was a quarter of the router's time.

* Graph: K user nodes, R RIS nodes, an edge (k, r) between every user and every RIS. Edge features are the log
  route gains (natural log, SNR-scaled) of the routes of user k that touch RIS r, the gain product of the route
  model: one hop BS -> r -> k (log sigma^2_{BS,r} + log sigma^2_{r,k}), the best two hops ending at r
  (max_s log sigma^2_{BS,s} + log sigma^2_{s,r} + log sigma^2_{r,k}) and the best two hops starting at r; each
  relative to the user's direct gain log ||w_k||^2 and with a flag where the route exists. User features: the
  direct gain; RIS features: log sigma^2_{BS,r} and the number of RISs it sees. Gains are shifted by one
  offset fitted on the first training batch (a buffer) and divided by 10.
* ``layers`` rounds of message passing, weights shared over users and over RISs (sum, mean and max
  aggregations only), so permuting the users or the RISs permutes the outputs: the policy runs at any K and R.
* Phase head, per RIS r: a softmax over the closed-form candidates of the route model (Mei & Zhang, IEEE WCL
  2021, eq. (8): theta = conj(sgn(v_out) sgn(u_in)), the RIS aligning its incoming beam u_in to its outgoing
  v_out): BS -> r -> k for every user, BS -> r -> t and s -> r -> k for every RIS pair that sees each other;
  theta_r = sgn(sum_c a_c theta_c) (the route scores a_c are reported as ``info["serve"]``, RIS r's weight on
  serving each user). Then every RIS is turned by the common phase exp(j phi_r) = sgn(sum_k a_{r,k} d_k^H c_k)
  that adds what it reflects (d_k) in phase with the rest of user k's signal (c_k), as ``route_single`` does for
  one user, and ``ascent_steps`` unrolled steps of phase ascent on the exact sum rate follow,
  phi <- phi + eta_t grad_phi C / rms(grad_phi C) (eta_t learned; deep unfolding, Pellaco, Bengtsson, Jalden).
* Precoder: ``precoder_steps`` unrolled WMMSE steps from RZF (:func:`ris_thz.beamforming.wmmse.unrolled_wmmse`,
  differentiable), tr(F F^H) = P_t; at evaluation ``eval_precoder_steps``.

The sum rate C = sum_k log2(1 + SINR_k) (eq. sys_6) of the composite channel of the network
(:func:`ris_thz.system.network_channel`: the direct path plus every walk through the RIS graph) is the
training objective, as for ``agent=sumrate``. Every RIS needs the same element count N (the candidates are
element-wise); N, M, K and R are free.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
from torch import nn

Tensor = torch.Tensor

ROUTER_FEATURES_EDGE = 7  # edge (k, r): 3 log route gains rel. direct, 3 existence flags, the user's direct gain
ROUTER_FEATURES_USER = 1
ROUTER_FEATURES_RIS = 2


@dataclass
class RouterConfig:
    """The learned router (:mod:`ris_thz.agents.router`), ``network=router`` with ``agent=sumrate`` on a
    ``scenario.kind=network`` scenario. Widths are embedding sizes; steps are unrolled iterations."""

    name: str = "router"
    kind: str = "router"  # the NETWORK_SCHEMAS key
    hidden: int = 64  # width of every node / edge embedding
    layers: int = 3  # message-passing rounds
    ascent_steps: int = 4  # unrolled phase-ascent steps on the exact sum rate after the head (0 = none)
    ascent_step: float = 0.3  # initial step eta_t (rad, on the rms-normalised phase gradient); learned
    cophase: bool = True  # turn every RIS by the common phase that adds it in phase with the rest of the signal
    precoder_steps: int = 10  # unrolled WMMSE steps (from RZF) inside the training objective and the ascent
    eval_precoder_steps: int = 100  # the final F at evaluation (same phases, better F: WMMSE from RZF is slow here)


def check_router_config(cfg: RouterConfig) -> RouterConfig:
    """One-line ValueErrors naming ``network.<key>`` and its range."""
    for key, lo in (("hidden", 1), ("layers", 1), ("ascent_steps", 0), ("precoder_steps", 0),
                    ("eval_precoder_steps", 0)):
        value = getattr(cfg, key)
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise ValueError(f"network.{key}: must be an integer >= {lo}, got {value!r}")
    step = cfg.ascent_step
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not (math.isfinite(step) and step > 0):
        raise ValueError(f"network.ascent_step: must be a finite number > 0 (rad), got {step!r}")
    if not isinstance(cfg.cophase, bool):
        raise ValueError(f"network.cophase: must be true or false, got {cfg.cophase!r}")
    return cfg


def as_router_config(cfg) -> RouterConfig:
    """``network`` (a RouterConfig or a mapping of its fields, e.g. a checkpoint's) as a checked RouterConfig;
    unknown keys and wrong types are refused by the project's one converter (:func:`ris_thz.schema.from_mapping`)."""
    from ..schema import from_mapping

    return check_router_config(from_mapping(RouterConfig, cfg or {}, prefix="network"))


POWER_ITERATIONS = 8  # per link; the LoS-dominated links are close to rank one (sigma_2 / sigma_1 small)


def dominant_triplet(H: Tensor, iters: int = POWER_ITERATIONS) -> tuple[Tensor, Tensor, Tensor]:
    """(sigma [B] >= 0, u [B, N_rx], v^H [B, N_tx]) of H [B, N_rx, N_tx] ~ sigma u v^H by ``iters`` power
    iterations on H^H H from v_0 = H^H 1 (sigma_1 exactly for a rank-one H; the error falls as
    (sigma_2 / sigma_1)^(2 iters) otherwise). A zero link gives sigma = 0."""
    tiny = torch.finfo(H.real.dtype).tiny
    v = H.mH.sum(-1)  # [B, N_tx]
    for _ in range(int(iters)):
        v = v / v.norm(dim=-1, keepdim=True).clamp_min(tiny)
        v = (H.mH @ (H @ v.unsqueeze(-1))).squeeze(-1)
    v = v / v.norm(dim=-1, keepdim=True).clamp_min(tiny)
    Hv = (H @ v.unsqueeze(-1)).squeeze(-1)
    sigma = Hv.norm(dim=-1)
    return sigma, Hv / sigma.clamp_min(tiny).unsqueeze(-1).to(Hv.dtype), v.conj()


def _gains(links, B: int, K: int, dtype, device):
    """Dominant triplets of every link as dense tensors over the R RISs: a
    :class:`ris_thz.beamforming.routing.LinkGains` (``log_bs`` [B, R], ``log_ris`` [B, R, R] with entry (r, s)
    the link s -> r, ``log_users`` [B, K, R]: log sigma^2, -inf where a link is missing; ``u_bs``, ``u_ris``
    receive-side, ``v_ris``, ``v_users`` transmit-side rows) whose BS and RIS-RIS triplets come from
    :func:`dominant_triplet` instead of the SVD (the user links are vectors: exact either way)."""
    from ..beamforming.routing import LinkGains

    g = LinkGains(dataclasses.replace(links, bs={}, ris={}), B, K, dtype, device)  # the users' part, the layout
    N = g.u_bs.shape[-1]
    if links.bs:
        keys = list(links.bs)
        sigma, u, _ = dominant_triplet(torch.stack([links.bs[r] for r in keys], 1).flatten(0, 1))
        g.log_bs[:, keys] = sigma.square().log().view(B, -1)
        g.u_bs[:, keys] = u.view(B, len(keys), N)
    if links.ris:
        keys = list(links.ris)
        sigma, u, vh = dominant_triplet(torch.stack([links.ris[k] for k in keys], 1).flatten(0, 1))
        rows, cols = [k[0] for k in keys], [k[1] for k in keys]
        g.log_ris[:, rows, cols] = sigma.square().log().view(B, -1)
        g.u_ris[:, rows, cols] = u.view(B, len(keys), N)
        g.v_ris[:, rows, cols] = vh.view(B, len(keys), N)
    return g


def _mlp(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, o), nn.ReLU(), nn.Linear(o, o), nn.LayerNorm(o))


def _sgn(x: Tensor) -> Tensor:
    """x / |x| (1 where x = 0): the unit-modulus projection, differentiable away from 0."""
    mag = x.abs()
    return torch.where(mag > 1e-30, x / mag.clamp_min(1e-30), torch.ones_like(x))


# ---- features ------------------------------------------------------------------------------------------------
class RouteFeatures:
    """Route gains and closed-form candidates of one normalised problem (no gradient: channel functions only).

    Attributes:
        edge: [B, K, R, 7] edge features (module doc; before the fitted offset), user [B, K, 1], ris [B, R, 2];
        cand: [B, R, C, N] unit-modulus candidate phases of every RIS, C = K + R + R K (BS->r->k, BS->r->t,
            s->r->k); cand_ok [B, R, C] whether the candidate's links exist; cand_user [C] the user a candidate
            serves (-1: none); cand_other [C] the other RIS (-1: none).
    """

    def __init__(self, problem):
        links = problem.network
        B, K, R = problem.batch_size, problem.num_users, links.num_ris
        with torch.no_grad():
            g = _gains(links, B, K, problem.w.dtype, problem.w.device)
            real = g.log_bs.dtype
            direct = problem.w.abs().square().sum(-1).to(real).clamp_min(1e-30).log()  # [B, K]
            one = g.log_bs.unsqueeze(1) + g.log_users  # [B, K, R]
            into = (g.log_bs.unsqueeze(1) + g.log_ris).amax(-1)  # [B, R]: best BS -> s -> r
            two_end = into.unsqueeze(1) + g.log_users  # [B, K, R]
            out_of = (g.log_ris.unsqueeze(1) + g.log_users.unsqueeze(-1)).amax(-2)  # [B, K, R]: max_t r -> t -> k
            two_start = g.log_bs.unsqueeze(1) + out_of
            gains = torch.stack([one, two_end, two_start], -1)  # [B, K, R, 3]
            ok = torch.isfinite(gains)
            rel = torch.where(ok, gains - direct[..., None, None], torch.zeros_like(gains))
            self.edge_gain = torch.where(ok, gains, torch.full_like(gains, math.nan))  # for the offset fit
            self.edge = torch.cat([rel, ok.to(real), direct[..., None, None].expand(B, K, R, 1)], -1)
            self.user = direct.unsqueeze(-1)
            sees = torch.isfinite(g.log_ris)
            bs_ok = torch.isfinite(g.log_bs)
            self.ris = torch.stack([torch.where(bs_ok, g.log_bs, torch.zeros_like(g.log_bs)),
                                    (sees.sum(-1) + sees.sum(-2)).to(real)], -1)
            # candidates (route model, module doc)
            sg = torch.sgn
            u_bs = sg(g.u_bs)  # [B, R, N]
            c1 = (sg(g.v_users) * u_bs.unsqueeze(1)).conj().transpose(1, 2)  # [B, R(r), K, N]: BS -> r -> k
            ok1 = (bs_ok.unsqueeze(1) & torch.isfinite(g.log_users)).transpose(1, 2)  # [B, R, K]
            c2 = (sg(g.v_ris) * u_bs.unsqueeze(1)).conj().transpose(1, 2)  # [B, R(r), R(t), N]: BS -> r -> t
            ok2 = (bs_ok.unsqueeze(1) & sees).transpose(1, 2)  # [B, r, t]: BS sees r, t sees r
            # s -> r -> k: u_ris[b, r, s] (incoming from s), v_users[b, k, r]
            c3 = (sg(g.u_ris).unsqueeze(3) * sg(g.v_users).transpose(1, 2).unsqueeze(2)).conj()  # [B, r, s, k, N]
            # BS sees s, s -> r exists, r sees k
            ok3 = ((torch.isfinite(g.log_ris) & bs_ok.unsqueeze(1)).unsqueeze(-1)
                   & torch.isfinite(g.log_users).transpose(1, 2).unsqueeze(2))  # [B, r, s, k]
            N = u_bs.shape[-1]
            self.cand = torch.cat([c1, c2, c3.reshape(B, R, R * K, N)], 2)
            self.cand_ok = torch.cat([ok1, ok2, ok3.reshape(B, R, R * K)], 2)
            dev = problem.w.device
            ks, rs = torch.arange(K, device=dev), torch.arange(R, device=dev)
            self.cand_user = torch.cat([ks, torch.full((R,), -1, device=dev), ks.repeat(R)])
            self.cand_other = torch.cat([torch.full((K,), -1, device=dev), rs, rs.repeat_interleave(K)])
        self.B, self.K, self.R = B, K, R


class RouterPolicy(nn.Module):
    """The learned router (module doc). ``forward(problem)`` -> (phases R x [B, N] unit modulus, F [B, M, K]
    with tr(F F^H) = 1 on the normalised problem, info)."""

    def __init__(self, cfg: RouterConfig | dict | None = None):
        super().__init__()
        cfg = as_router_config(cfg if cfg is not None else RouterConfig())
        self.cfg = cfg
        H = int(cfg.hidden)
        self.edge_in = _mlp(ROUTER_FEATURES_EDGE, H)
        self.user_in = _mlp(ROUTER_FEATURES_USER, H)
        self.ris_in = _mlp(ROUTER_FEATURES_RIS, H)
        self.edge_up = nn.ModuleList(_mlp(3 * H, H) for _ in range(cfg.layers))
        self.user_up = nn.ModuleList(_mlp(3 * H, H) for _ in range(cfg.layers))
        self.ris_up = nn.ModuleList(_mlp(4 * H, H) for _ in range(cfg.layers))
        # candidate scores: BS->r->k from (RIS r, edge (k, r)); BS->r->t from (r, t); s->r->k from (r, s, (k, r))
        self.score_user = nn.Sequential(nn.Linear(2 * H, H), nn.ReLU(), nn.Linear(H, 1))
        self.score_ris = nn.Sequential(nn.Linear(2 * H, H), nn.ReLU(), nn.Linear(H, 1))
        self.score_last = nn.Sequential(nn.Linear(3 * H, H), nn.ReLU(), nn.Linear(H, 1))
        steps = int(cfg.ascent_steps)
        self.log_eta = nn.Parameter(torch.full((steps,), math.log(float(cfg.ascent_step))))
        self.register_buffer("offset", torch.zeros(()))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    # -- graph network --------------------------------------------------------------------------------------
    def embed(self, f: RouteFeatures) -> tuple[Tensor, Tensor, Tensor]:
        """(users [B, K, H], RISs [B, R, H], edges [B, K, R, H]) after ``layers`` rounds."""
        if not bool(self.fitted) and self.training:
            with torch.no_grad():
                vals = f.edge_gain[..., 0]
                vals = vals[torch.isfinite(vals)]
                self.offset.fill_(float(vals.mean() - f.user.mean()) if vals.numel() else 0.0)
                self.fitted.fill_(True)
        dt = self.offset.dtype
        edge, user, ris = f.edge.to(dt).clone(), f.user.to(dt).clone(), f.ris.to(dt).clone()
        edge[..., :3] = (edge[..., :3] - self.offset) / 10.0
        edge[..., 6] = edge[..., 6] / 10.0
        user = user / 10.0
        ris[..., 0] = ris[..., 0] / 10.0
        e, u, r = self.edge_in(edge), self.user_in(user), self.ris_in(ris)
        for eu, uu, ru in zip(self.edge_up, self.user_up, self.ris_up):
            e = e + eu(torch.cat([e, u.unsqueeze(2).expand_as(e), r.unsqueeze(1).expand_as(e)], -1))
            u = u + uu(torch.cat([u, e.mean(2), e.amax(2)], -1))
            r = r + ru(torch.cat([r, e.mean(1), e.amax(1), r.mean(1, keepdim=True).expand_as(r)], -1))
        return u, r, e

    def candidate_logits(self, f: RouteFeatures, r: Tensor, e: Tensor) -> Tensor:
        """[B, R, C] scores of the closed-form candidates (-inf where a link is missing)."""
        B, K, R, H = e.shape
        er = e.transpose(1, 2)  # [B, R(r), K, H]
        ri = r.unsqueeze(2)
        s1 = self.score_user(torch.cat([ri.expand(B, R, K, H), er], -1)).squeeze(-1)  # [B, r, k]
        s2 = self.score_ris(torch.cat([ri.expand(B, R, R, H), r.unsqueeze(1).expand(B, R, R, H)], -1)).squeeze(-1)
        s3 = self.score_last(torch.cat([ri.unsqueeze(3).expand(B, R, R, K, H),
                                        r.unsqueeze(1).unsqueeze(3).expand(B, R, R, K, H),
                                        er.unsqueeze(2).expand(B, R, R, K, H)], -1)).squeeze(-1)  # [B, r, s, k]
        logits = torch.cat([s1, s2, s3.reshape(B, R, R * K)], 2)
        return logits.masked_fill(~f.cand_ok, -math.inf)

    # -- phases and precoder --------------------------------------------------------------------------------
    def forward(self, problem, precoder_steps: int | None = None) -> tuple[list[Tensor], Tensor, dict]:
        from ..beamforming.wmmse import unrolled_wmmse
        from ..system import network_channel, sum_rate

        if problem.network is None:
            raise ValueError("network=router: the learned router needs scenario.kind=network channels")
        steps = int(self.cfg.precoder_steps if precoder_steps is None else precoder_steps)
        f = RouteFeatures(problem)
        B, K, R = f.B, f.K, f.R
        u, r, e = self.embed(f)
        logits = self.candidate_logits(f, r, e)
        none = ~f.cand_ok.any(-1, keepdim=True)  # a RIS with no candidate: theta = 1
        a = torch.softmax(torch.where(none, torch.zeros_like(logits), logits), -1)
        a = torch.where(none, torch.zeros_like(a), a)
        cdt = f.cand.dtype
        theta = _sgn((a.to(cdt).unsqueeze(-1) * f.cand).sum(2))  # [B, R, N]
        theta = torch.where(none, torch.ones_like(theta), theta)
        users = f.cand_user
        serve = torch.zeros(B, R, K, dtype=a.dtype, device=a.device)  # RIS r's weight on serving user k
        has = users >= 0
        serve = serve.index_add(2, users[has], a[..., has])
        links = problem.network
        phases = [theta[:, i] for i in range(R)]
        if self.cfg.cophase:  # every RIS turned against the same phases (Jacobi): independent of the RIS order
            full = network_channel(links, problem.w, phases)
            turns = []
            for i in range(R):
                off = [t if j != i else torch.zeros_like(t) for j, t in enumerate(phases)]
                c = network_channel(links, problem.w, off)
                weight = (serve[:, i] + 1e-6).to(cdt)  # [B, K]
                turns.append(_sgn((((full - c).conj() * c).sum(-1) * weight).sum(-1)))  # [B]
            phases = [t * turn.unsqueeze(-1) for t, turn in zip(phases, turns)]
        if len(self.log_eta):
            phases = self._ascent(problem, phases, int(self.cfg.precoder_steps))
        h = network_channel(links, problem.w, phases)
        F = unrolled_wmmse(h, steps, 1.0, 1.0)  # from RZF: the same precoder as inside the objective
        info = {"serve": serve.detach(), "sum_rate": sum_rate(h, F, 1.0).detach()}
        return phases, F, info

    def _ascent(self, problem, phases: list[Tensor], steps: int) -> list[Tensor]:
        """Unrolled phase ascent on the exact sum rate (module doc); differentiable in training."""
        from ..beamforming.wmmse import unrolled_wmmse
        from ..system import network_channel, sum_rate

        create = torch.is_grad_enabled() and self.training
        angle = torch.stack([torch.angle(t) for t in phases], 1)  # [B, R, N] real
        with torch.enable_grad():
            if not create:
                angle = angle.detach().requires_grad_(True)
            elif not angle.requires_grad:
                angle = angle.requires_grad_(True)
            for t in range(len(self.log_eta)):
                theta = torch.polar(torch.ones_like(angle), angle)
                h = network_channel(problem.network, problem.w, [theta[:, i] for i in range(theta.shape[1])])
                rate = sum_rate(h, unrolled_wmmse(h, steps, 1.0, 1.0), 1.0)
                (grad,) = torch.autograd.grad(rate.sum(), angle, create_graph=create)
                rms = grad.square().mean((-2, -1), keepdim=True).sqrt().clamp_min(1e-12)
                angle = angle + self.log_eta[t].exp() * grad / rms
                if not create:
                    angle = angle.detach().requires_grad_(True)
        theta = torch.polar(torch.ones_like(angle), angle if create else angle.detach())
        return [theta[:, i] for i in range(theta.shape[1])]


def router_sum_rate(policy: RouterPolicy, problem, precoder_steps: int | None = None
                    ) -> tuple[Tensor, Tensor, list[Tensor], dict]:
    """(sum rate [B] in bit/s/Hz, F [B, M, K], phases, info) of the router's action on the normalised
    ``problem`` (noise 1, power 1: the rates equal those of the original channels)."""
    from ..system import network_channel, sum_rate

    phases, F, info = policy(problem, precoder_steps)
    h = network_channel(problem.network, problem.w, phases)
    return sum_rate(h, F, 1.0), F, phases, info


__all__ = ["RouterConfig", "RouterPolicy", "RouteFeatures", "as_router_config", "check_router_config",
           "router_sum_rate"]
