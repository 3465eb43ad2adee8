"""Permutation-equivariant learned beamformer (a GNN over users and RISs), trained on the exact sum rate.

After Jiang, Cheng, Yu, "Learning to reflect and to beamform for intelligent reflecting surface with implicit
channel estimation" (IEEE JSAC 2021): one node per user k and one node per RIS i.

* User features, per hop i: the cascaded factor G_k^(i) = diag(l_k^(i)) R_i [N_i, M] with every other hop at
  theta = 1 (:func:`ris_thz.system.hop_factors`; for I = 1 this is Jiang's G_k = diag(g_k) H_1), flattened,
  plus the direct link w_k. Everything is scaled by sqrt(P_t) / sigma_n (the SNR scale of
  :func:`ris_thz.beamforming.base.normalise`) and by one scalar per input group fitted once on the first
  training batch (buffers, part of ``state_dict``): THz entries are ~1e-6.
* RIS node i starts from the mean of the user embeddings. Each layer: user k <- phi_u(x_k, mean_{j != k}
  psi_u(x_j), x_R1..x_RI); RIS i <- phi_Ri(x_Ri, max_k psi_Ri(x_k)).
* Phase heads, per RIS i (theta_i before the env's |theta| = 1 projection):
  ``linear`` -- Linear(x_Ri) -> 2 N_i reals (Jiang's head);
  ``beam``   -- sum_k a_k conj(G_k^(i) v_k^(i)) / rms, with a BS beam v_k^(i) = Linear(x_k) (M complex) and user
  weights a = softmax_k(Linear(x_k)): the single-user optimum "focus RIS i on user k for BS beam v_k" is one
  point of this family, and the head is invariant to a permutation of the users for any K;
  ``both`` (default) -- their sum.
* F head (``env.action_mode=full`` only): f_k = Linear(x_k) (M complex, shared across users), the env
  normalises tr(F F^H) = P_t. Permuting the users permutes the columns of F.

All weights are shared across users, so a policy built at K = 4 runs at K = 6. N_i, M and I are fixed at
construction (read from the env). :class:`FlatMLPPolicy` is the non-equivariant baseline on the same
features (concatenated over users; fixed K).

The modules read the raw channel keys ``("channels", "H_i" | "g" | "w" | "noise_power")`` of an env built
with ``env.keep_state=true`` and write ``"action"`` [B, D_a] in the env's layout (``env.layout``).

Wideband (``scenario.subcarriers`` S > 1): the network sees the subcarriers of
``env.wideband_observation`` and is trained on the band rate (the env's reward). ``center``: the features,
heads and alignment steps above on the channels of subcarrier S // 2, unchanged. ``edges`` / ``all`` (S_obs
observed subcarriers, a subcarrier axis in the channel keys): a user's input is its features stacked over the
S_obs subcarriers (D = S_obs (2 M sum_i N_i + 2 M)); the beam head and each refinement step align to the sum over
the observed subcarriers, theta_i <- sum_s sum_k a_k conj(G_{k,s}^(i) v_{k,s}) / rms_{k,s} (one frequency-flat
profile that is coherent over the band); ``user_chains`` / ``chain_rates`` run on the centre subcarrier.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from ..envs import unwrap
from .config import GNNConfig
from ..envs.layout import complex_to_features
from ..beamforming.alignment import (candidate_sum_rates, chain_sum_rates, hop_beam_gains, hop_user_factor,
                                     sum_rate_direction, user_alignment)
from ..system import cascaded_channel, feasible_phases, tie_phases

Tensor = torch.Tensor

PHASE_HEADS = ("linear", "beam", "both")


_ACT = {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh}


def _as_config(cfg) -> GNNConfig:
    if cfg is None:
        return GNNConfig()
    if isinstance(cfg, GNNConfig):
        return cfg
    if dataclasses.is_dataclass(cfg):
        cfg = dataclasses.asdict(cfg)
    known = {f.name for f in dataclasses.fields(GNNConfig)}
    data = dict(cfg)
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"gnn config: unknown key(s) {unknown}; known: {sorted(known)}")
    out = GNNConfig(**data)
    if out.arch not in ("gnn", "mlp"):
        raise ValueError(f"gnn config arch: expected 'gnn' or 'mlp', got {out.arch!r}")
    if out.phase_head not in PHASE_HEADS:
        raise ValueError(f"gnn config phase_head: expected one of {list(PHASE_HEADS)}, got {out.phase_head!r}")
    if out.activation not in _ACT:
        raise ValueError(f"gnn config activation: expected one of {sorted(_ACT)}, got {out.activation!r}")
    if out.arch == "mlp" and (int(out.refine_steps) or int(out.user_chains)):
        raise ValueError("gnn config: refine_steps / user_chains need arch='gnn' (they use the user selection)")
    if int(out.refine_steps) < 0 or int(out.user_chains) < 0 or int(out.rate_steps) < 0:
        raise ValueError(f"gnn config: refine_steps, user_chains and rate_steps must be >= 0, got "
                         f"{out.refine_steps}, {out.user_chains}, {out.rate_steps}")
    if out.arch == "mlp" and int(out.rate_steps):
        raise ValueError("gnn config: rate_steps needs arch='gnn'")
    if bool(out.chain_rates) and not int(out.user_chains):
        raise ValueError("gnn config chain_rates: needs user_chains >= 1 (it scores the users' chains)")
    if int(out.hidden) < 1 or int(out.layers) < 1:
        raise ValueError(f"gnn config: hidden and layers must be >= 1, got {out.hidden}, {out.layers}")
    return out


def _mlp(in_dim: int, out_dim: int, act: type[nn.Module], layer_norm: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Linear(in_dim, out_dim), act()]
    if layer_norm:
        layers.append(nn.LayerNorm(out_dim))
    return nn.Sequential(*layers)


# ---- features ----------------------------------------------------------------------------------------------
def read_channels(td, num_hops: int) -> tuple[list[Tensor], Tensor | None, Tensor, Tensor]:
    """(H [I complex], g, w, noise [B]) from the raw ``("channels", ...)`` real views of a tensordict."""
    c = lambda key: torch.view_as_complex(td.get(("channels", key)).contiguous())  # noqa: E731
    H = [c(f"H_{i + 1}") for i in range(num_hops)]
    g = c("g") if num_hops else None
    return H, g, c("w"), td.get(("channels", "noise_power"))


def user_factors(H: list[Tensor], g: Tensor, phases: list[Tensor] | None = None) -> list[Tensor]:
    """Per hop i the user-side cascaded factors G_k^(i) = diag(l_k^(i)) R_i [B, K, N_i, M] (other hops at
    ``phases``, default theta = 1): h_k^T = theta_i^T G_k^(i) + (terms without theta_i)."""
    if phases is None:
        phases = [torch.ones(h.shape[0], h.shape[1], dtype=h.dtype, device=h.device) for h in H]
    return [hop_user_factor(H, g, phases, i) for i in range(len(H))]


class _Features(nn.Module):
    """SNR-scaled, fitted-scale user features [B, K, D] (+ the complex factors the beam head needs)."""

    def __init__(self, num_hops: int, power: float, observed: int = 1):
        super().__init__()
        self.I, self.power = int(num_hops), float(power)
        self.observed = int(observed)  # wideband: subcarriers on the channel keys' axis 1 (1 = no axis)
        self.register_buffer("scale", torch.ones(num_hops + 1))  # one scalar per hop factor + one for w
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    def forward(self, td) -> tuple[Tensor, list[Tensor]]:
        H, g, w, noise = read_channels(td, self.I)
        S_obs = self.observed
        if S_obs > 1:  # [B, S_obs, ...] -> rows b S_obs + s (the layout of ris_thz.system.tie_phases)
            H, g, w = [h.flatten(0, 1) for h in H], g.flatten(0, 1), w.flatten(0, 1)
            noise = noise.repeat_interleave(S_obs, 0)
        snr = (self.power / noise.to(w.real.dtype)).sqrt().reshape(-1, 1, 1)  # [B, 1, 1]
        G = [f * snr.unsqueeze(-1).to(f.dtype) for f in user_factors(H, g)] if self.I else []
        wn = w * snr.to(w.dtype)
        if not bool(self.fitted) and self.training:
            with torch.no_grad():
                rms = [f.abs().square().mean().sqrt() for f in G] + [wn.abs().square().mean().sqrt()]
                rms = torch.stack(rms).to(self.scale)
                self.scale.copy_(torch.where(rms > 0, 1.0 / rms, torch.ones_like(rms)))
                self.fitted.fill_(True)
        s = self.scale.to(w.real.dtype)
        Gs = [f * s[i] for i, f in enumerate(G)]
        if S_obs > 1:  # a user's features stacked over the observed subcarriers; G_i as [B, S_obs, K, N_i, M]
            Gs = [f.reshape(-1, S_obs, *f.shape[1:]) for f in Gs]
            K = w.shape[1]
            parts = [torch.view_as_real(f).transpose(1, 2).reshape(f.shape[0], K, -1) for f in Gs]
            wr = (wn * s[-1]).reshape(-1, S_obs, *wn.shape[1:])
            parts.append(torch.view_as_real(wr).transpose(1, 2).reshape(wr.shape[0], K, -1))
            return torch.cat(parts, -1).float(), Gs
        B, K = w.shape[:2]
        parts = [torch.view_as_real(f).reshape(B, K, -1) for f in Gs]
        parts.append(torch.view_as_real(wn * s[-1]).reshape(B, K, -1))
        return torch.cat(parts, -1).float(), Gs


def _complex_out(x: Tensor) -> Tensor:
    """[..., 2n] reals ([Re, Im] halves) -> complex [..., n]."""
    n = x.shape[-1] // 2
    return torch.complex(x[..., :n], x[..., n:])


def _beam_phases_weighted(G: Tensor, v: Tensor, a: Tensor) -> Tensor:
    """sum_k a_k conj(G_k v_k) / rms_k: [B, N] complex (G [B, K, N, M], v [B, K, M], a [B, K] real)."""
    return _weighted_alignment((G @ v.to(G.dtype).unsqueeze(-1)).squeeze(-1), a)


def _weighted_alignment(t: Tensor, a: Tensor) -> Tensor:
    """sum_k a_k conj(t_k) / rms_k: [B, N] complex from the per-user gains t_k = G_k v_k [B, K, N]."""
    rms = t.abs().square().mean(-1, keepdim=True).sqrt()
    t = t / rms.clamp_min(torch.finfo(rms.dtype).tiny)
    return (a.to(t.dtype).unsqueeze(-1) * t.conj()).sum(-2)


def _beam_phases(G: Tensor, v: Tensor, score: Tensor) -> Tensor:
    """sum_k softmax(score)_k conj(G_k v_k) / rms_k: [B, N] complex (G [B, K, N, M], v [B, K, M])."""
    return _beam_phases_weighted(G, v, torch.softmax(score, dim=-1))


class GNNPolicy(nn.Module):
    """Equivariant user/RIS graph network (module doc). forward(td) -> action [B, D_a]."""

    hardware = None  # RISHardware of the env (make_gnn_actor sets it): the refinement aligns to realised phases

    def __init__(self, M: int, Ns: list[int], *, power: float, full: bool, layout: str, cfg: GNNConfig,
                 observed: int = 1, centre: int = 0):
        super().__init__()
        self.M, self.Ns, self.I, self.full, self.layout, self.cfg = M, list(Ns), len(Ns), bool(full), layout, cfg
        act, h, ln = _ACT[cfg.activation], int(cfg.hidden), bool(cfg.layer_norm)
        self.observed, self.centre = int(observed), int(centre)  # wideband: S_obs and the centre's position
        self.features = _Features(self.I, power, self.observed)
        self.user_chains = int(cfg.user_chains)
        if self.user_chains and not int(cfg.refine_steps):
            raise ValueError("gnn config user_chains: needs refine_steps >= 1 (the chains are mixed by the selection)")
        self.chain_rates = bool(cfg.chain_rates)
        self.select_best, self.select_chains = bool(cfg.select_best), int(cfg.select_chains)
        if self.select_chains < 1:
            raise ValueError(f"gnn config select_chains: must be >= 1, got {cfg.select_chains}")
        if self.select_best and not self.user_chains:
            raise ValueError("gnn config select_best: needs user_chains >= 1 (it compares against the users' chains); "
                             "set network.select_best=false with network.user_chains=0")
        in_dim = (self.observed * (2 * M * sum(self.Ns) + 2 * M) + (1 if self.user_chains else 0)
                  + (1 if self.chain_rates else 0))
        self.encode = _mlp(in_dim, h, act, ln)
        self.user_msg = nn.ModuleList(_mlp(h, h, act, False) for _ in range(cfg.layers))
        self.user_upd = nn.ModuleList(_mlp((2 + self.I) * h, h, act, ln) for _ in range(cfg.layers))
        self.ris_msg = nn.ModuleList(nn.ModuleList(_mlp(h, h, act, False) for _ in range(self.I))
                                     for _ in range(cfg.layers))
        self.ris_upd = nn.ModuleList(nn.ModuleList(_mlp(2 * h, h, act, ln) for _ in range(self.I))
                                     for _ in range(cfg.layers))
        head = cfg.phase_head
        self.lin_heads = nn.ModuleList(nn.Linear(h, 2 * n) for n in self.Ns) if head in ("linear", "both") else None
        if head in ("beam", "both"):
            self.beam_heads = nn.ModuleList(nn.Linear(h, 2 * M + 1) for _ in self.Ns)
        else:
            self.beam_heads = None
        self.F_head = nn.Linear(h, 2 * M) if self.full else None
        self.refine_steps = int(cfg.refine_steps)
        if self.refine_steps:
            self.select = nn.Linear(h, 1)
            self.keep = nn.Parameter(torch.zeros(self.refine_steps))  # softplus(gamma_s): weight of theta_prev
        if self.user_chains:  # selection skip: score_k += beta log(1 + gain_k), i.e. start near "argmax gain"
            self.gain_beta = nn.Parameter(torch.tensor(10.0))
        if self.chain_rates:  # and += beta_C log(1 + C_k): start near align's "best chain by sum rate"
            self.rate_beta = nn.Parameter(torch.tensor(10.0))
        self.rate_steps = int(cfg.rate_steps)
        if self.rate_steps:  # softplus(mu_s) = 1 at the start: a ~1 rad step on the most-moved elements
            self.rate_mu = nn.Parameter(torch.full((self.rate_steps,), 0.5413))

    def forward(self, td) -> Tensor:
        x_in, G = self.features(td)
        S_obs = self.observed
        if self.refine_steps or self.user_chains or self.rate_steps:
            H, g, w, noise = read_channels(td, self.I)
            snr = (self.features.power / noise.to(w.real.dtype)).sqrt().reshape(-1, 1, 1).to(w.dtype)
            if S_obs > 1:  # snr [B, 1, 1, 1] against [B, S_obs, K, .]
                snr = snr.unsqueeze(1)
            g, w = g * snr, w * snr  # h_eff in units of sigma_n / sqrt(P_t): O(1) entries
            if S_obs > 1:  # the chains on the centre subcarrier; refinement on all observed rows (b S_obs + s)
                c = self.centre
                Hc, gc, wc = [h[:, c] for h in H], g[:, c], w[:, c]
                H, g, w = [h.flatten(0, 1) for h in H], g.flatten(0, 1), w.flatten(0, 1)
            else:
                Hc, gc, wc = H, g, w
        if self.user_chains:
            chain_theta, chain_gain = user_alignment(Hc, gc, wc, self.user_chains, hardware=self.hardware)
            x_in = torch.cat([x_in, torch.log1p(chain_gain).unsqueeze(-1).to(x_in.dtype)], -1)
        if self.chain_rates:
            chain_rate = torch.log1p(chain_sum_rates(Hc, gc, wc, chain_theta))  # [B, K]
            x_in = torch.cat([x_in, chain_rate.unsqueeze(-1).to(x_in.dtype)], -1)
        x = self.encode(x_in)  # [B, K, h]
        K = x.shape[-2]
        r = [x.mean(-2) for _ in range(self.I)]  # RIS nodes [B, h]
        for l in range(self.cfg.layers):
            m = self.user_msg[l](x)
            others = (m.sum(-2, keepdim=True) - m) / max(K - 1, 1)  # mean over the other users
            x_new = self.user_upd[l](torch.cat([x, others] + [ri.unsqueeze(-2).expand_as(x) for ri in r], -1))
            r = [self.ris_upd[l][i](torch.cat([ri, self.ris_msg[l][i](x).max(-2).values], -1))
                 for i, ri in enumerate(r)]
            x = x_new
        parts = []
        if self.full:
            F = _complex_out(self.F_head(x)).transpose(-2, -1)  # [B, M, K]
            parts.append(complex_to_features(F, 2, self.layout))
        thetas = []
        for i in range(self.I):
            theta = 0
            if self.lin_heads is not None:
                theta = theta + _complex_out(self.lin_heads[i](r[i]))
            if self.beam_heads is not None:
                out = self.beam_heads[i](x)
                if S_obs > 1:  # the same beams on every observed subcarrier, aligned to their sum
                    theta = theta + _beam_phases(G[i], _complex_out(out[..., :-1]).unsqueeze(1),
                                                 out[..., -1].unsqueeze(1)).sum(1)
                else:
                    theta = theta + _beam_phases(G[i], _complex_out(out[..., :-1]), out[..., -1])
            thetas.append(theta)
        if self.refine_steps:
            score = self.select(x).squeeze(-1)
            if self.user_chains:
                score = score + self.gain_beta * torch.log1p(chain_gain).to(score.dtype)
                if self.chain_rates:
                    score = score + self.rate_beta * chain_rate.to(score.dtype)
                a = torch.softmax(score, -1).to(w.dtype).unsqueeze(-1)
                thetas = [t + (a * c).sum(-2) for t, c in zip(thetas, chain_theta)]
            thetas = self._refine(H, g, w, thetas, score)
        if self.rate_steps:
            thetas = self._rate_ascent(H, g, w, thetas)
        if self.select_best and not self.training:
            thetas = self._best_of_chains(Hc, gc, wc, thetas, chain_theta, chain_gain)
        parts += [complex_to_features(t, 1, self.layout) for t in thetas]
        return torch.cat(parts, -1)

    def _refine(self, H, g, w, thetas, score):
        """Unrolled alignment steps (``refine_steps``, see :class:`GNNConfig`); wideband with S_obs observed
        subcarriers (H, g, w as rows b S_obs + s): each step aligns to the sum over those rows (module doc)."""
        S_obs = self.observed
        a = torch.softmax(score, -1)
        a_rows = a if S_obs == 1 else a.repeat_interleave(S_obs, 0)
        tied = self._rows
        # b-bit / practical RIS: each step aligns to the phases the RIS realises, gradients pass the
        # quantiser straight through (ideal hardware: the unit-modulus projection, unchanged)
        theta = [feasible_phases(t.to(w.dtype), self.hardware, True) for t in thetas]
        keep = nn.functional.softplus(self.keep)
        for s in range(self.refine_steps):
            for i in range(self.I):
                rows = tied(theta)
                h = cascaded_channel(H, g, w, rows)  # [B, K, M]
                # G_k^(i) conj(h_k) at the current other-hop phases, without the [B, K, N_i, M] tensor
                new = _weighted_alignment(hop_beam_gains(H, g, rows, i, h.conj()), a_rows)
                if S_obs > 1:
                    new = new.reshape(-1, S_obs, new.shape[-1]).sum(1)
                theta[i] = feasible_phases(new + keep[s].to(new.real.dtype) * theta[i], self.hardware, True)
        return theta

    def _best_of_chains(self, H, g, w, thetas, chains, gains):
        """``select_best`` (eval mode): per channel, the best of the network's phases and the ``select_chains``
        user chains of highest single-user gain by the closed-form sum rate (wmmse3 precoder; wideband: on the
        centre subcarrier)."""
        theta = [feasible_phases(t.to(w.dtype), self.hardware) for t in thetas]
        if chains[0].shape[1] > self.select_chains:  # only the strongest chains compete (K + 1 -> m + 1 rates)
            top = gains.topk(self.select_chains, dim=-1).indices  # [B, m]
            chains = [c.gather(1, top.unsqueeze(-1).expand(-1, -1, c.shape[-1])) for c in chains]
        cands = [torch.cat([t.unsqueeze(1), c], 1) for t, c in zip(theta, chains)]  # [B, 1 + K, N_i]
        best = candidate_sum_rates(H, g, w, cands).argmax(-1)  # [B]
        pick = torch.arange(best.shape[0], device=best.device)
        return [c[pick, best] for c in cands]

    def _rows(self, theta: list[Tensor]) -> list[Tensor]:
        """Per-channel phases on the channel rows (wideband: repeated over the S_obs observed subcarriers)."""
        return theta if self.observed == 1 else [tie_phases(t, self.observed) for t in theta]

    def _rate_ascent(self, H, g, w, thetas):
        """Unrolled sum-rate ascent (``rate_steps``, see :class:`GNNConfig`); wideband: the direction is summed
        over the observed subcarrier rows (the band-rate direction of one frequency-flat profile)."""
        S_obs = self.observed
        theta = [feasible_phases(t.to(w.dtype), self.hardware, True) for t in thetas]
        mu = nn.functional.softplus(self.rate_mu)
        for s in range(self.rate_steps):
            for i in range(self.I):
                d = sum_rate_direction(H, g, w, self._rows(theta), i)
                if S_obs > 1:
                    d = d.reshape(-1, S_obs, d.shape[-1]).sum(1)
                d = d / d.abs().square().mean(-1, keepdim=True).sqrt().clamp_min(torch.finfo(d.real.dtype).tiny)
                theta[i] = feasible_phases(theta[i] + mu[s].to(d.real.dtype) * d, self.hardware, True)
        return theta


class FlatMLPPolicy(nn.Module):
    """Non-equivariant baseline: the same user features concatenated over the K users -> MLP -> action."""

    def __init__(self, M: int, K: int, Ns: list[int], *, power: float, full: bool, layout: str, cfg: GNNConfig,
                 observed: int = 1, centre: int = 0):
        super().__init__()
        self.M, self.K, self.Ns, self.full, self.layout = M, K, list(Ns), bool(full), layout
        act, h = _ACT[cfg.activation], int(cfg.hidden)
        self.features = _Features(len(Ns), power, observed)
        dims = [K * int(observed) * (2 * M * sum(self.Ns) + 2 * M)] + [h] * int(cfg.layers)
        body: list[nn.Module] = []
        for a, b in zip(dims[:-1], dims[1:]):
            body += [nn.Linear(a, b), act()] + ([nn.LayerNorm(b)] if cfg.layer_norm else [])
        self.body = nn.Sequential(*body)
        self.out = nn.Linear(h, (2 * M * K if full else 0) + 2 * sum(self.Ns))

    def forward(self, td) -> Tensor:
        x, _ = self.features(td)
        y = self.out(self.body(x.reshape(x.shape[0], -1)))
        parts, off = [], 0
        shapes = ([(self.M, self.K)] if self.full else []) + [(n,) for n in self.Ns]
        for shape in shapes:  # [Re, Im] halves per block -> the env's layout
            n = 2 * int(torch.tensor(shape).prod())
            parts.append(complex_to_features(_complex_out(y[..., off:off + n]).reshape(-1, *shape), len(shape),
                                             self.layout))
            off += n
        return torch.cat(parts, -1)


def make_gnn_actor(env, cfg=None) -> TensorDictModule:
    """A TensorDictModule ``channels -> "action"`` for ``env`` (RISEnv or TransformedEnv built with
    ``env.keep_state=true``): M, K, N_i, I, action mode, layout and P_t are read from the env; ``cfg`` is a
    :class:`GNNConfig`, a dict or None (defaults)."""
    base = unwrap(env)
    cfg = _as_config(cfg)
    if base.I == 0:
        raise ValueError("make_gnn_actor: needs at least one RIS (scenario.num_hops >= 1)")
    # wideband: the observed subcarriers on the channel keys' axis 1, and the centre's position there
    observed = len(base.obs_subcarriers) if getattr(base, "obs_axis", False) else 1
    centre = base.obs_subcarriers.index(base.S // 2) if observed > 1 else 0
    kw = dict(power=base.power, full=base.full, layout=base.cfg.layout, cfg=cfg, observed=observed, centre=centre)
    if cfg.arch == "gnn":
        net = GNNPolicy(base.M, list(base.Ns), **kw)
        net.hardware = getattr(base, "ris_hardware", None)  # the RIS elements, not a parameter
    else:
        net = FlatMLPPolicy(base.M, base.K, list(base.Ns), **kw)
    in_keys = [("channels", f"H_{i + 1}") for i in range(base.I)] + [("channels", "g"), ("channels", "w"),
                                                                      ("channels", "noise_power")]
    return TensorDictModule(_TDWrapper(net), in_keys=in_keys, out_keys=["action"])


class _TDWrapper(nn.Module):
    """Adapts ``net(td)`` to TensorDictModule's positional in_keys."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net
        self.I = net.features.I

    def forward(self, *tensors: Tensor) -> Tensor:
        from tensordict import TensorDict

        keys = [f"H_{i + 1}" for i in range(self.I)] + ["g", "w", "noise_power"]
        td = TensorDict({("channels", k): t for k, t in zip(keys, tensors)}, batch_size=tensors[-1].shape[:1])
        return self.net(td)


__all__ = ["FlatMLPPolicy", "GNNConfig", "GNNPolicy", "PHASE_HEADS", "hop_user_factor", "make_gnn_actor",
           "read_channels", "user_factors"]
