"""Single-user alignment: the whole RIS chain focused on one user's beam (a classical heuristic, no learning).

With the other hops fixed, the composite channel of user k is affine in the phases of hop i,
h_k^T = theta_i^T G_k^(i) + (terms without theta_i), G_k^(i) = diag(l_k^(i)) R_i [N_i, M]
(:func:`ris_thz.system.hop_factors`). For a BS beam v, |h_k^T v| is maximised over |theta_i| = 1 by
theta_i = Proj_1(conj(G_k^(i) v)); with v = conj(h_k) (MRT to user k) every round of "MRT, then align hop 1, ...,
hop I" never lowers the single-user gain ||h_k||^2 (block ascent; cf. Wu & Zhang 2019 for one hop).

``solve("align")`` runs these rounds from theta = 1 for every user (batched as B * K chains) and keeps the
user whose phases give the best sum rate with a fixed-phase precoder: K sum-rate evaluations per channel. At
low SNR with strong LoS (``scenario=paper_aperture``: ~2 bit/s/Hz over 4 users) serving the best-aligned user
is near the sum-rate optimum, so this is the yardstick a learned beamformer must beat there; with i.i.d.
Rayleigh channels at high SNR (where the sum rate needs all users) it is weak. The GNN policy
(:mod:`ris_thz.agents.gnn`) uses the same chains as features and as a candidate start.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from ..system import cascaded_channel, feasible_phases, hop_factors, sum_rate
from .linear import rzf
from .wmmse import unrolled_wmmse

Tensor = torch.Tensor


def hop_user_factor(H: Sequence[Tensor], g: Tensor, phases: Sequence[Tensor], hop: int) -> Tensor:
    """G_k^(i) of hop ``hop`` (0-based) with the other hops at ``phases``: [B, K, N_i, M]."""
    R, L = hop_factors(H, g, phases, hop)
    return L.unsqueeze(-1) * R.unsqueeze(-3)


def hop_beam_gains(H: Sequence[Tensor], g: Tensor, phases: Sequence[Tensor], hop: int, beams: Tensor) -> Tensor:
    """G_k^(i) v_k for every user k without building G [B, K, N_i, M]: l_k * (R_i v_k), [B, K, N_i]
    (``beams`` v [B, K, M]; R_i, l_k from :func:`ris_thz.system.hop_factors`). One [N_i, M] x [M, K] product
    per channel instead of K [N_i, M] x [M] products on a K-fold tensor (and its backward)."""
    R, L = hop_factors(H, g, phases, hop)
    return L * (R @ beams.to(R.dtype).transpose(-2, -1)).transpose(-2, -1)


@torch.no_grad()
def user_alignment(H: Sequence[Tensor], g: Tensor, w: Tensor, rounds: int,
                   hardware=None) -> tuple[list[Tensor], Tensor]:
    """Per user k, ``rounds`` rounds of single-user alignment from theta = 1 (module doc).

    Args:
        H: I tensors [B, N_1, M], [B, N_{i+1}, N_i]; g: [B, K, N_I]; w: [B, K, M] (any common scale).
        rounds: alignment rounds (>= 0; 0 returns theta = 1).
        hardware: the RIS elements (RISHardware; None = ideal): every hop's aligned phases are realised by
            :func:`ris_thz.system.feasible_phases` (b-bit: the nearest level), so later hops align to them.

    Returns:
        (phases: I tensors [B, K, N_i], unit modulus, chain k focused on user k;
        gain [B, K]: ||h_k||^2 of user k under its own chain's phases, in the units of the inputs squared).
    """
    B, K, M = w.shape
    # chain k of channel b holds its own phases theta_i[b, k]: every product below is a [K, N] x [N, N'] matrix
    # product per channel (row k carries chain k), never a K-fold copy of H
    theta = [torch.ones(B, K, h.shape[1], dtype=w.dtype, device=w.device) for h in H]
    for _ in range(int(rounds)):
        for i in range(len(H)):
            v = _chain_channels(H, g, w, theta).conj()  # MRT to the chain's user [B, K, M]
            y = v @ H[0].transpose(-2, -1)  # R_i v_k, from the BS side: [B, K, N_1] ... [B, K, N_i]
            for j in range(1, i + 1):
                y = (y * theta[j - 1]) @ H[j].transpose(-2, -1)
            l = g  # l_k^(i) from the user side: [B, K, N_I] ... [B, K, N_i]
            for j in range(len(H) - 1, i, -1):
                l = (l * theta[j]) @ H[j]
            theta[i] = feasible_phases((l * y).conj(), hardware)  # conj(G_k^(i) v_k), G_k v_k = l_k * (R_i v_k)
    gain = _chain_channels(H, g, w, theta).abs().square().sum(-1)
    return theta, gain


def _chain_channels(H: Sequence[Tensor], g: Tensor, w: Tensor, theta: Sequence[Tensor]) -> Tensor:
    """h_k [B, K, M] of user k under its own chain's phases theta_i[:, k] (eq. sys_1, from the user side)."""
    if not H:  # I = 0: the direct links only
        return w
    x = g
    for H_i, t in zip(reversed(H), reversed(theta)):
        x = (x * t) @ H_i
    return x + w


@torch.no_grad()
def chain_sum_rates(H: Sequence[Tensor], g: Tensor, w: Tensor, chains: Sequence[Tensor]) -> Tensor:
    """Sum rate [B, K] of every user's chain (``chains``: I tensors [B, K, N_i] from :func:`user_alignment`) for
    all K users, with the RZF precoder at unit power and noise (so pass channels scaled by sqrt(P_t) / sigma_n):
    the K evaluations by which ``solve("align")`` picks its user, in closed form."""
    B, K, _ = w.shape
    rep = lambda t: t.repeat_interleave(K, 0)  # noqa: E731  (chain b * K + k)
    theta = [c.reshape(B * K, -1) for c in chains]
    h = cascaded_channel([rep(h_i) for h_i in H], rep(g), rep(w), theta)
    return sum_rate(h, rzf(h, 1.0, 1.0), 1.0).reshape(B, K)


def candidate_channels(H: Sequence[Tensor], g: Tensor, w: Tensor, candidates: Sequence[Tensor]) -> Tensor:
    """Composite channels [B, C, K, M] of all K users under each of C phase candidates (``candidates``: I
    tensors [B, C, N_i]; eq. sys_1 from the user side), broadcasting H over the candidates (no C-fold copy)."""
    x = g.unsqueeze(1)  # [B, 1, K, N_I]
    for H_i, t in zip(reversed(H), reversed(candidates)):
        x = (x * t.unsqueeze(-2)) @ H_i.unsqueeze(1)  # [B, C, K, N_{i-1}]
    return x + w.unsqueeze(1)


@torch.no_grad()
def candidate_sum_rates(H: Sequence[Tensor], g: Tensor, w: Tensor, candidates: Sequence[Tensor],
                        precoder_iters: int = 3) -> Tensor:
    """Sum rate [B, C] (eq. sys_6) of each phase candidate with ``precoder_iters`` unrolled WMMSE steps from RZF
    (the sumrate learner's env precoder ``wmmse3``), at unit power and noise (pass channels scaled by
    sqrt(P_t) / sigma_n)."""
    h = candidate_channels(H, g, w, candidates)
    B, C, K, M = h.shape
    flat = h.reshape(B * C, K, M)
    F = unrolled_wmmse(flat, int(precoder_iters), 1.0, 1.0)
    return sum_rate(flat, F, 1.0).reshape(B, C)


def sum_rate_direction(H: Sequence[Tensor], g: Tensor, w: Tensor, phases: Sequence[Tensor], hop: int,
                       precoder_iters: int = 3) -> Tensor:
    """The ascent direction of the sum rate (eq. sys_6) in the phases of hop ``hop`` at fixed precoder:
    ln(2) dC/dtheta_i^* [B, N_i] (the conjugate-Wirtinger gradient; torch autograd stores twice it for a complex
    leaf).

    Channels in units of sigma_n / sqrt(P_t) (unit noise and power). F is ``precoder_iters`` unrolled WMMSE
    steps from RZF at the current phases (:func:`~.wmmse.unrolled_wmmse`), held fixed for the derivative. With
    a_kj = h_k f_j, T_k = sum_j |a_kj|^2 + 1 and I_k = T_k - |a_kk|^2, ln(2) C = sum_k ln T_k - ln I_k and
    d|a_kj|^2 / dtheta^* = a_kj conj(G_k f_j) (h_k^T = theta_i^T G_k^(i) + const), so

        ln(2) dC/dtheta_i^* = conj(sum_k G_k^(i) v_k),   v_k = sum_j conj(c_kj) f_j,
        c_kj = a_kj (1 / T_k - [j != k] / I_k).

    For one user with MRT this is the alignment step of :func:`user_alignment` (v = conj(h) scaled); with K users
    it weighs every user's beam by what it adds to the sum rate and subtracts the interference it causes."""
    h = cascaded_channel(H, g, w, phases)  # [B, K, M]
    with torch.no_grad():  # F is held fixed: no gradient flows through the precoder's own iterations
        F = unrolled_wmmse(h, int(precoder_iters), 1.0, 1.0)  # [B, M, K]
    a = h @ F  # [B, K, K]: a[k, j] = h_k f_j
    p = a.abs().square()
    total = p.sum(-1) + 1.0
    interference = total - torch.diagonal(p, dim1=-2, dim2=-1)
    K = a.shape[-1]
    off = 1.0 - torch.eye(K, dtype=p.dtype, device=p.device)
    c = a * (1.0 / total.unsqueeze(-1) - off / interference.unsqueeze(-1)).to(a.dtype)
    v = c.conj() @ F.transpose(-2, -1)  # [B, K, M]: v_k = sum_j conj(c_kj) f_j
    return hop_beam_gains(H, g, phases, hop, v).sum(-2).conj()
