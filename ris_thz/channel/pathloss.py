"""Large-scale gains: spreading loss, absorption loss, element gains and thermal noise (paper eqs. modelthz2-5).

Every formula lives here once; the LoS links (:mod:`.fading`, :mod:`.scenario`) and the multi-ray model (:mod:`.multiray`) call
these functions. All take python floats or tensors (broadcasting) and return the same kind.
"""

from __future__ import annotations

import math

import torch

from .constants import SPEED_OF_LIGHT, THERMAL_NOISE_PSD_DBM_HZ, dbm_to_watt

ELEMENT_MODELS = ("isotropic", "aperture", "cos_q")


def _exp(x):
    return torch.exp(x) if isinstance(x, torch.Tensor) else math.exp(x)


def spreading_loss(frequency_hz, distance_m):
    r"""Free-space spreading amplitude :math:`H_{spread}(f, d) = \frac{c}{4 \pi f d}` (eq. modelthz3).

    For a reflected ray pass the unfolded path length :math:`d_{i1} + d_{i2}` (eq. modelthz5).

    Args:
        frequency_hz: f in Hz.
        distance_m: d in m, > 0, any shape.

    Returns:
        Amplitude gain (unitless, <= 1 beyond lambda / (4 pi)), same shape as ``distance_m``.
    """
    return SPEED_OF_LIGHT / (4.0 * math.pi * frequency_hz * distance_m)


def absorption_loss(kappa_per_m, distance_m):
    r"""Molecular absorption amplitude :math:`H_{molec} = e^{-\frac{1}{2} \kappa(f) d}` (eq. modelthz3).

    Args:
        kappa_per_m: absorption coefficient kappa in 1/m (:func:`ris_thz.channel.molecular_absorption`).
        distance_m: d in m (the unfolded length d_i1 + d_i2 for a reflected ray, eq. modelthz5).
    """
    return _exp(-0.5 * kappa_per_m * distance_m)


def los_gain(frequency_hz, distance_m, kappa_per_m=0.0):
    r"""LoS amplitude :math:`\beta = H_{spread}(f, d) \cdot H_{molec}(f, d)` (eq. modelthz2).

    This is the paper's per-hop Friis factor for isotropic elements: every element pair of hop i gets
    :math:`\beta_i = \frac{\lambda}{4 \pi d_i} e^{-\kappa d_i / 2}`.
    """
    return spreading_loss(frequency_hz, distance_m) * absorption_loss(kappa_per_m, distance_m)


def free_space_path_loss_db(frequency_hz, distance_m):
    r"""FSPL :math:`20 \log_{10}(4 \pi f d / c)` in dB (10 m at 0.12 THz: 94.03 dB)."""
    loss = spreading_loss(frequency_hz, distance_m)
    return -20.0 * (loss.log10() if isinstance(loss, torch.Tensor) else math.log10(loss))


def element_gain(element_model: str, cos_angle, *, side: str, spacing_wl: float, cos_q_exponent: float = 3.0):
    r"""Power gain of one RIS element towards a direction at angle theta from the surface normal.

    ==============  ==========================================================================================
    ``isotropic``    1 on both sides (the paper's per-hop Friis; no angular dependence, no back side).
    ``aperture``     plate / physical-aperture model: :math:`G = 4 \pi A \cos\theta / \lambda^2` on both sides,
                     :math:`A = (s \lambda)^2` the element area (2 lambda spacing: 16 pi = 17.0 dBi at broadside).
                     The product of both sides reproduces the plate's bistatic RCS
                     :math:`\sigma = 4 \pi A^2 \cos\theta_i \cos\theta_r / \lambda^2`.
    ``cos_q``        Tang et al., "Wireless communications with reconfigurable intelligent surface: path loss
                     modeling and experimental measurement", IEEE TWC 2021, eq. (4) with
                     :math:`F(\theta) = \cos^q\theta`: incident side captures :math:`A F(\theta_i)`
                     (gain :math:`4 \pi A F / \lambda^2`), re-radiating side has gain :math:`G F(\theta_r)` with
                     :math:`G = 4\pi / \oint F d\Omega = 2(q + 1)` (q = 3: G = 8).
    ==============  ==========================================================================================

    Directions behind the surface (cos theta < 0) get gain 0 in the ``aperture`` and ``cos_q`` models.

    Args:
        element_model: one of ``isotropic``, ``aperture``, ``cos_q``.
        cos_angle: cos theta between the element normal and the direction of the other end, tensor of any shape.
        side: ``"rx"`` (the element receives: incidence) or ``"tx"`` (the element re-radiates).
        spacing_wl: element spacing s in wavelengths (element area (s lambda)^2).
        cos_q_exponent: q of the ``cos_q`` pattern.

    Returns:
        Power gain (linear), same shape as ``cos_angle``.
    """
    if element_model not in ELEMENT_MODELS:
        raise ValueError(f"element_model: unknown {element_model!r}; allowed: {', '.join(ELEMENT_MODELS)}")
    if side not in ("rx", "tx"):
        raise ValueError(f"side: must be 'rx' or 'tx', got {side!r}")
    if element_model == "isotropic":
        return torch.ones_like(cos_angle)
    front = cos_angle.clamp_min(0.0)
    aperture_gain = 4.0 * math.pi * spacing_wl**2  # 4 pi A / lambda^2 with A = (s lambda)^2
    if element_model == "aperture":
        return aperture_gain * front
    pattern = front**cos_q_exponent
    if side == "rx":
        return aperture_gain * pattern
    return 2.0 * (cos_q_exponent + 1.0) * pattern


def noise_power_w(
    bandwidth_hz: float, noise_psd_dbm_hz: float = THERMAL_NOISE_PSD_DBM_HZ, noise_figure_db: float = 0.0
) -> float:
    r"""Receiver noise power :math:`\sigma_n^2` in W: -174 dBm/Hz + 10 log10(B) + NF (12 GHz: -73.2 dBm)."""
    if not bandwidth_hz > 0:
        raise ValueError(f"bandwidth_hz: must be > 0 Hz, got {bandwidth_hz}")
    return dbm_to_watt(noise_psd_dbm_hz + 10.0 * math.log10(bandwidth_hz) + noise_figure_db)


def receiver_loss(channel: torch.Tensor | None, loss_db: float) -> torch.Tensor | None:
    r"""Apply ``scenario.extra_loss_db`` L to a link into the users: amplitude :math:`10^{-L/20}` (power :math:`10^{-L/10}`).

    It hits every user's received signal once, through every path (g_k of the last RIS and the direct w_k), so
    for the rates it is the same as a noise figure higher by L dB. It stands for what the paper's budget leaves
    out (implementation, polarisation, pointing or body losses); ``scenario=paper_calibrated`` fits L so that the
    paper's 1 Gbps crossings fall inside its 1-20 m axis (:mod:`ris_thz.experiments.calibrate`).

    Args:
        channel: complex tensor (any shape) or None (no RIS: g is None).
        loss_db: L >= 0 in dB.
    """
    if channel is None:
        return None
    return channel * 10.0 ** (-float(loss_db) / 20.0)
