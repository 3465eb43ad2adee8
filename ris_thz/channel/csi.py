"""Imperfect channel state information: what the BS knows of the channels (``csi_nmse``, ``csi.model``).

Everything that *designs* (the solvers, the policy's input, the env's observation and phases-mode precoder)
sees the estimate; everything that *scores* (sum rates, rewards) sees the true channels. The estimate is

    X^ = X + E,   E ~ CN(0, nmse * p_X I),   E[E] = 0,   E ||E||^2 / ||X||^2 = nmse      (per link X)

the statistical CSI-error model of Zhou et al., "A Framework of Robust Transmission Design for IRS-Aided MISO
Communications With Imperfect Cascaded Channels", IEEE TSP 2020 (error variance proportional to the power of
the channel it corrupts, NMSE = its ratio). Two models say *which* channel the error lies on:

* ``gaussian`` -- every link independently (:func:`gaussian_link_estimate`): each hop matrix H_i (one link, p =
  the mean |entry|^2 of H_i per realisation), and each user's g_k and w_k (one link per user: p = the mean
  |entry|^2 of that user's row per realisation, so every user's estimate has NMSE ``nmse``).
* ``cascaded`` -- the error on each user's cascaded channel G_k, the quantity uplink pilots estimate: the map
  (theta_I (x) ... (x) theta_1) -> g_k^T Phi_I H_I ... Phi_1 H_1 (an [N_I ... N_1, M] tensor; for I = 1,
  G_k = diag(g_k) H_1 [N, M]) with ||G_k||_F^2 = E_theta ||g_k^T Phi_I H_I ... Phi_1 H_1||^2 over uniform
  phases (:func:`cascaded_power`). The error is put where the (H, g, w) form can hold it exactly: on the user
  factor g_k, with the chain between fixed nodes (BS -> RIS_1 -> ... -> RIS_I, H_i) known -- the links that do
  not move and are estimated over many coherence blocks (Wang, Fang, Duan, Li, "Channel estimation for RIS-
  assisted multiuser communications: exploiting the common BS-RIS channel", IEEE TWC 2020). With
  g^_k = g_k + e_k, e_k ~ CN(0, s_k^2 I) and s_k^2 = nmse ||G_k||_F^2 / (1^T u) (:func:`cascaded_user_variance`),
  the cascaded error E_k = G^_k - G_k has E ||E_k||_F^2 = nmse ||G_k||_F^2 exactly, for every I. The direct
  link w_k gets its own error of NMSE ``nmse`` (as in ``gaussian``). Limitation: E_k is not white over the
  N_I ... N_1 M entries of G_k (it lies in the span of the known chain: E_k = diag(e_k) H_I ... for I = 1); a
  white error on G_k has no exact (H, g, w) form (the users' G_k would no longer share H_1) and the solvers
  work on that form.

``nmse`` is linear (0 = perfect CSI, 1 = 0 dB: an error as strong as the channel); figures sweeping dB pass
10^(x / 10). The error's random stream is its own generator (:func:`csi_generator`, seed + :data:`CSI_SEED_OFFSET`),
so switching the error on never changes the true channels drawn with a seed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from .container import Channels
from .random import complex_normal, make_generator, real_dtype

Tensor = torch.Tensor

CSI_MODELS = ("gaussian", "cascaded")
CSI_SEED_OFFSET = 104729  # the 10000th prime: the error stream of seed s is seed s + this (never a channel stream)


@dataclass
class CSIConfig:
    """What the BS knows of the channels (the ``csi`` node; short key ``csi_nmse``).

    Attributes:
        nmse: normalised mean squared error of the estimate, linear, >= 0 (0 = perfect CSI, the default).
        model: ``gaussian`` (every link H_i, g_k, w_k) | ``cascaded`` (each user's cascaded channel G_k and w_k).
    """

    nmse: float = 0.0
    model: str = "gaussian"


def validate_csi(nmse, model: str) -> None:
    """ValueError naming ``csi_nmse`` (a finite number >= 0) or ``csi.model`` (gaussian | cascaded)."""
    if isinstance(nmse, bool) or not isinstance(nmse, (int, float)) or not math.isfinite(nmse) or nmse < 0:
        raise ValueError(f"csi_nmse: must be a finite number >= 0 (linear NMSE, 0 = perfect CSI), got {nmse!r}")
    if model not in CSI_MODELS:
        raise ValueError(f"csi.model: expected one of {list(CSI_MODELS)}, got {model!r}")


def as_csi_config(csi) -> CSIConfig:
    """A validated :class:`CSIConfig` from None (perfect CSI), a CSIConfig or a mapping of its fields."""
    if csi is None:
        return CSIConfig()
    if isinstance(csi, CSIConfig):
        out = csi
    else:
        get = csi.get if hasattr(csi, "get") else (lambda k, d=None: getattr(csi, k, d))
        out = CSIConfig(nmse=get("nmse", 0.0), model=get("model", "gaussian"))
    validate_csi(out.nmse, out.model)
    return CSIConfig(nmse=float(out.nmse), model=str(out.model))


def csi_enabled(csi) -> bool:
    """True when the BS works on an estimate (nmse > 0)."""
    return as_csi_config(csi).nmse > 0


def csi_label(csi) -> dict:
    """The CSI setting as results / summary fields: ``{"csi_nmse": nmse, "csi_model": model or "perfect"}``."""
    c = as_csi_config(csi)
    return {"csi_nmse": c.nmse, "csi_model": c.model if c.nmse > 0 else "perfect"}


def csi_generator(seed: int, device=None) -> torch.Generator:
    """The error stream of a channel set drawn with ``seed``: seed + :data:`CSI_SEED_OFFSET`."""
    return make_generator(int(seed) + CSI_SEED_OFFSET, device if device is not None else "cpu")


def mean_power(x: Tensor, dims) -> Tensor:
    """Average power per entry, mean |x|^2 over ``dims`` (kept), real: the p of a link."""
    return x.abs().square().mean(dim=dims, keepdim=True)


def add_error(x: Tensor, variance: Tensor, generator: torch.Generator | None) -> Tensor:
    """x + E with E ~ CN(0, variance) entrywise (``variance`` broadcasts against x), unbiased."""
    if x.numel() == 0:
        return x.clone()
    noise = complex_normal(x.shape, generator, dtype=x.dtype).to(x.device)
    return x + variance.sqrt().to(real_dtype(x.dtype)) * noise


def gaussian_link_estimate(x: Tensor, nmse: float, dims, generator: torch.Generator | None) -> Tensor:
    """X^ = X + E, E ~ CN(0, nmse * mean_{dims} |X|^2): one link's estimate of NMSE ``nmse`` (Zhou et al.,
    IEEE TSP 2020, statistical model). ``dims``: the entries of one link (H_i: (-2, -1); g, w: -1, per user)."""
    return add_error(x, nmse * mean_power(x, dims), generator)


def cascaded_power(H: list[Tensor], g: Tensor) -> tuple[Tensor, Tensor]:
    """(||G_k||_F^2 [B, K, 1], 1^T u [B, 1, 1]) of the cascaded channels G_k of all users.

    u = P_I ... P_1 1_M [B, N_I] (P_i = |H_i|^2 entrywise) is the power each last-RIS element receives from the
    BS averaged over uniform independent phases theta_1..theta_{I-1}, so ||G_k||_F^2 = sum_n |g_kn|^2 u_n =
    E_theta ||g_k^T Phi_I H_I ... Phi_1 H_1||^2 (E[theta theta^H] = I for every RIS)."""
    B = g.shape[0]
    u = torch.ones(B, H[0].shape[-1], 1, dtype=real_dtype(g.dtype), device=g.device)
    for H_i in H:
        u = H_i.abs().square() @ u  # [B, N_i, 1]
    u = u.squeeze(-1)  # [B, N_I]
    power = (g.abs().square() * u.unsqueeze(1)).sum(-1, keepdim=True)  # [B, K, 1]
    return power, u.sum(-1).view(B, 1, 1)


def cascaded_user_variance(H: list[Tensor], g: Tensor, nmse: float) -> Tensor:
    """s_k^2 [B, K, 1] of the user-factor error e_k ~ CN(0, s_k^2 I) that gives each cascaded channel G_k an
    error of NMSE ``nmse``: s_k^2 = nmse ||G_k||_F^2 / (1^T u), since E ||E_k||_F^2 = s_k^2 1^T u."""
    power, total = cascaded_power(H, g)
    return nmse * power / total.clamp_min(torch.finfo(power.dtype).tiny)


def estimate_channels(channels: Channels, nmse: float, model: str = "gaussian",
                      generator: torch.Generator | None = None) -> tuple[Channels, Channels]:
    """(true, estimated) channels: the BS's estimate with error of NMSE ``nmse`` under ``model`` (module
    docstring). ``nmse = 0`` returns the true channels themselves as the estimate (same tensors, no draw).

    Draw order (fixed, so a seed gives one estimate): gaussian -- H_1 .. H_I, g, w; cascaded -- g, w. The
    estimate keeps the true noise power (the BS knows sigma^2). Batched over B, on the channels' device.
    """
    validate_csi(nmse, model)
    if nmse == 0:
        return channels, channels
    if generator is not None and generator.device != channels.device:
        raise ValueError(f"generator: on {generator.device}, the channels on {channels.device}")
    H = list(channels.H)
    if model == "gaussian":
        H_est = [gaussian_link_estimate(H_i, nmse, (-2, -1), generator) for H_i in H]
        g_est = gaussian_link_estimate(channels.g, nmse, -1, generator) if H else channels.g
    else:
        H_est = H
        g_est = add_error(channels.g, cascaded_user_variance(H, channels.g, nmse), generator) if H else channels.g
    w_est = gaussian_link_estimate(channels.w, nmse, -1, generator)
    # every other field (noise power, RIS hardware, ...) is the channels': the BS knows them
    estimate = dataclasses.replace(channels, H=H_est, g=g_est, w=w_est,
                                   meta={**channels.meta, "csi": {"nmse": float(nmse), "model": model}})
    return channels, estimate


def estimate_for(channels: Channels, csi, seed: int) -> Channels:
    """The estimate of a seeded channel set under the ``csi`` setting (its own stream, :func:`csi_generator` of
    ``seed``); the channels themselves with perfect CSI. The one rule every evaluation uses."""
    c = as_csi_config(csi)
    if c.nmse == 0:
        return channels
    return estimate_channels(channels, c.nmse, c.model, csi_generator(seed, channels.device))[1]


def estimate_or_none(channels: Channels, csi, seed: int) -> Channels | None:
    """:func:`estimate_for`, or None with perfect CSI (``csi`` None or nmse = 0): the ``estimates=`` argument of
    the evaluation, the env and the figure runner, where None means "design on the true channels"."""
    return estimate_for(channels, csi, seed) if csi is not None and csi_enabled(csi) else None
