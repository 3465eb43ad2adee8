"""Per-link LoS components and Rician small-scale fading (paper eq. sys_11)."""

from __future__ import annotations

import math

import torch

from .geometry import LinkGeometry
from .pathloss import element_gain, los_gain
from .random import draw_device, real_dtype

Tensor = torch.Tensor


def carrier_phase(distance_m: Tensor, wavelength_m: float, dtype: torch.dtype = torch.complex64) -> Tensor:
    r"""Propagation phase :math:`e^{-j 2 \pi d / \lambda}` (the delay term :math:`e^{-j 2\pi f \tau}` of eq. modelthz1).

    The phase is reduced modulo 2 pi in float64 before the cast, so complex64 keeps ~1e-7 rad accuracy at
    d / lambda ~ 1e4.
    """
    cycles = distance_m / wavelength_m
    angle = (-2 * math.pi) * (cycles - cycles.floor())
    angle = angle.to(real_dtype(dtype))
    return torch.polar(torch.ones_like(angle), angle)


def link_amplitude(
    geometry: LinkGeometry,
    *,
    frequency_hz: float,
    kappa_per_m: float,
    element_model: str,
    spacing_wl: float,
    cos_q_exponent: float = 3.0,
) -> Tensor:
    r"""Large-scale amplitude of every element pair: :math:`\beta \sqrt{G_{tx}(\theta_{tx}) G_{rx}(\theta_{rx})}`.

    :math:`\beta` is the LoS amplitude of eq. modelthz2 at the pair's distance; G are the RIS element gains of
    :func:`ris_thz.channel.element_gain` (1 at a BS antenna or a user, i.e. where the geometry has no normal).

    Returns:
        [..., R, T] float64.
    """
    amp = los_gain(frequency_hz, geometry.amplitude_distance, kappa_per_m)
    if element_model == "isotropic":  # unit gains: skip the work
        return amp
    gain = None
    for cos, side in ((geometry.cos_tx, "tx"), (geometry.cos_rx, "rx")):
        if cos is not None:
            g = element_gain(element_model, cos, side=side, spacing_wl=spacing_wl, cos_q_exponent=cos_q_exponent)
            gain = g if gain is None else gain * g
    return amp if gain is None else amp * gain.sqrt()


def rician_weights(k_factor: float) -> tuple[float, float]:
    r"""(:math:`\sqrt{K/(K+1)}`, :math:`\sqrt{1/(K+1)}`); K = inf gives pure LoS (1, 0)."""
    if not k_factor >= 0:
        raise ValueError(f"rician k_factor: must be >= 0 (linear, inf = pure LoS), got {k_factor}")
    if math.isinf(k_factor):
        return 1.0, 0.0
    return math.sqrt(k_factor / (k_factor + 1.0)), math.sqrt(1.0 / (k_factor + 1.0))


def rician_fading(
    amplitude: Tensor,
    los_phase: Tensor,
    k_factor: float,
    batch_shape: tuple,
    generator: torch.Generator | None = None,
    device=None,
) -> Tensor:
    r"""Rician channel :math:`\mathbf{H} = \sqrt{\beta}\,(\sqrt{\tfrac{K}{K+1}} \bar{\mathbf{H}}
    + \sqrt{\tfrac{1}{K+1}} \tilde{\mathbf{H}})` (eq. sys_11).

    :math:`\bar{\mathbf{H}}` holds the unit-modulus LoS phases, :math:`\tilde{\mathbf{H}}` is i.i.d. CN(0, 1),
    and :math:`\sqrt{\beta}` (``amplitude``) is the per element pair large-scale amplitude, so
    :math:`E|H_{nm}|^2 = \beta_{nm}` and the LoS-to-scattered power ratio is K.

    Args:
        amplitude: [..., R, T] real large-scale amplitude (broadcast to the output).
        los_phase: [..., R, T] complex unit-modulus LoS term; its dtype is the output dtype.
        k_factor: Rician K (linear).
        batch_shape: full output shape [B, ..., R, T] (the NLoS draw's shape).
        generator: seeded stream for the NLoS draw (its device is where the draw happens).
        device: output device.

    Returns:
        complex tensor of shape ``batch_shape``.
    """
    los_w, nlos_w = rician_weights(k_factor)
    real = los_phase.real.dtype
    amp = amplitude.to(real)
    los = (los_w * amp) * los_phase
    if nlos_w == 0:
        return los.expand(batch_shape).contiguous()
    # Draw the real and imaginary parts directly and mix in place: two passes over the [B, ..., R, T] tensor
    # (this is the hot loop of the sampler; it is bound by the Gaussian draws).
    rand_device = draw_device(generator, device)
    out = torch.randn(*batch_shape, 2, generator=generator, device=rand_device, dtype=real).to(device)
    out.mul_((nlos_w * math.sqrt(0.5)) * amp[..., None])
    out.add_(torch.view_as_real(los))
    return torch.view_as_complex(out)
