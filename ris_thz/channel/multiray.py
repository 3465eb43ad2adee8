"""Multi-ray small-scale model: LoS plus a few single-bounce scattered rays per link (eqs. modelthz1, modelthz4-5).

Each ray i leaves the transmitter, hits a rough scatterer zeta_i and reaches the receiver. Its amplitude is
H_refl,i * H_spread(f, d_i1 + d_i2) * H_molec(f, d_i1 + d_i2) (eq. modelthz4), its delay
tau_i = (d_i1 + d_i2) / c enters as a phase (eq. modelthz1). Across the arrays each ray is a plane wave
(scatterers are in the far field of the elements), so a link is H = H_LoS + A diag(alpha) B^T: a sum of
rank-one terms computed with one batched matmul.
"""

from __future__ import annotations

import math

import torch

from .constants import SPEED_OF_LIGHT
from .fading import carrier_phase
from .pathloss import element_gain, los_gain
from .random import draw_device

Tensor = torch.Tensor


def fresnel_reflection_te(cos_incidence: Tensor, refractive_index: complex) -> Tensor:
    r"""Fresnel reflection coefficient of a smooth dielectric half-space, TE polarisation:

    :math:`\gamma_{TE} = \frac{\cos\theta_i - \sqrt{n^2 - \sin^2\theta_i}}{\cos\theta_i + \sqrt{n^2 - \sin^2\theta_i}}`
    (Piesiewicz et al. 2007; Han et al. 2014 use it inside H_refl of eq. modelthz5).

    Args:
        cos_incidence: cos theta_i, real tensor in [0, 1].
        refractive_index: complex n = n' - j n'' of the scatterer material (plaster ~ 2.24 - 0.025j).

    Returns:
        complex128 tensor of the input's shape.
    """
    cos_i = cos_incidence.to(torch.complex128)
    root = torch.sqrt(complex(refractive_index) ** 2 - (1 - cos_i**2))
    return (cos_i - root) / (cos_i + root)


def rayleigh_roughness(frequency_hz: float, roughness_m: float, cos_incidence: Tensor) -> Tensor:
    r"""Rayleigh roughness factor (amplitude) :math:`\rho = e^{-8 \pi^2 f^2 \sigma^2 \cos^2\theta_i / c^2}`.

    Args:
        roughness_m: standard deviation sigma of the surface height in m (plaster ~ 0.05 mm).
    """
    return torch.exp(-8 * math.pi**2 * frequency_hz**2 * roughness_m**2 * cos_incidence**2 / SPEED_OF_LIGHT**2)


def reflection_coefficient(frequency_hz, cos_incidence, refractive_index, roughness_m) -> Tensor:
    r""":math:`H_{refl} = \gamma_{TE}(\theta_i) \rho(\theta_i)` (eq. modelthz5: the rough-surface reflection)."""
    return fresnel_reflection_te(cos_incidence, refractive_index) * rayleigh_roughness(
        frequency_hz, roughness_m, cos_incidence
    )


def draw_scatterers(
    tx_centre: Tensor, rx_centre: Tensor, num_scatterers: int, generator: torch.Generator | None = None
) -> Tensor:
    """Scatterer points uniform in the horizontal annulus d/2 <= r <= d around the link midpoint (d = |rx - tx|).

    Outside the Thales circle every specular bounce has theta_i < 45 degrees, so no ray grazes along the LoS
    corridor (objects inside it would block the LoS instead); rays come out ~5-15 dB below the LoS.

    Args:
        tx_centre, rx_centre: [..., 3] float64 (leading dimensions include the batch).

    Returns:
        [..., S, 3] float64 on the generator's device, then moved to the centres' device.
    """
    shape = torch.broadcast_shapes(tx_centre.shape, rx_centre.shape)[:-1]
    rand_device = draw_device(generator, tx_centre.device)
    u = torch.rand(*shape, num_scatterers, 2, generator=generator, device=rand_device, dtype=torch.float64)
    u = u.to(tx_centre.device)
    mid = 0.5 * (tx_centre + rx_centre)
    d = (rx_centre - tx_centre).norm(dim=-1, keepdim=True)
    radius = 0.5 * d * (1 + 3 * u[..., 0]).sqrt()  # uniform in area: r^2 uniform in [(d/2)^2, d^2]
    angle = 2 * math.pi * u[..., 1]
    offset = torch.stack([radius * angle.cos(), radius * angle.sin(), torch.zeros_like(radius)], dim=-1)
    return mid[..., None, :] + offset


def multiray_nlos(
    tx_pos: Tensor,
    rx_pos: Tensor,
    scatterers: Tensor,
    *,
    tx_normal: Tensor | None,
    rx_normal: Tensor | None,
    frequency_hz: float,
    wavelength_m: float,
    kappa_per_m: float,
    element_model: str,
    spacing_wl: float,
    cos_q_exponent: float,
    refractive_index: complex,
    roughness_m: float,
    dtype: torch.dtype = torch.complex64,
) -> Tensor:
    r"""Sum of the scattered rays :math:`\sum_i H_i^{NLOS} e^{-j 2\pi f \tau_{NLOS_i}}` (eqs. modelthz1, modelthz4).

    Args:
        tx_pos: [..., T, 3]; rx_pos: [..., R, 3]; scatterers: [..., S, 3] (float64, leading dims broadcast).
        tx_normal, rx_normal: [..., 3] RIS normals (element gains), None for a BS antenna or a user.

    Returns:
        [..., R, T] complex ``dtype``.
    """
    tx_c = tx_pos.mean(-2, keepdim=True)  # [..., 1, 3]
    rx_c = rx_pos.mean(-2, keepdim=True)
    out_leg = scatterers - tx_c  # [..., S, 3]
    in_leg = rx_c - scatterers
    d1 = out_leg.norm(dim=-1)
    d2 = in_leg.norm(dim=-1)
    u_dep, u_arr = out_leg / d1[..., None], in_leg / d2[..., None]
    # Specular bounce: the local surface normal bisects the two legs, so cos theta_i = sqrt((1 - u_dep.u_arr) / 2).
    cos_inc = ((1 - (u_dep * u_arr).sum(-1)) / 2).clamp(0.0, 1.0).sqrt()
    alpha = reflection_coefficient(frequency_hz, cos_inc, refractive_index, roughness_m)
    alpha = alpha * los_gain(frequency_hz, d1 + d2, kappa_per_m)  # spreading/absorption over d_i1 + d_i2
    for normal, direction, side in ((tx_normal, u_dep, "tx"), (rx_normal, -u_arr, "rx")):
        if normal is not None:
            cos = (normal[..., None, :] * direction).sum(-1)
            alpha = alpha * element_gain(element_model, cos, side=side, spacing_wl=spacing_wl,
                                         cos_q_exponent=cos_q_exponent).sqrt()
    alpha = alpha.to(dtype) * carrier_phase(d1 + d2, wavelength_m, dtype)  # delay tau_i = (d_i1 + d_i2) / c
    # Plane-wave array responses: extra path (r - r_c).u_arr at the receiver, -(t - t_c).u_dep at the transmitter.
    rx_extra = (rx_pos - rx_c) @ u_arr.transpose(-1, -2)  # [..., R, S]
    tx_extra = -((tx_pos - tx_c) @ u_dep.transpose(-1, -2))  # [..., T, S]
    a = carrier_phase(rx_extra, wavelength_m, dtype)
    b = carrier_phase(tx_extra, wavelength_m, dtype)
    return (a * alpha[..., None, :]) @ b.transpose(-1, -2)
