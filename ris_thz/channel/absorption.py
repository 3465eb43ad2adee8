"""Molecular absorption coefficient kappa(f) of humid air (the paper's alpha_molec, eq. modelthz3).

Two models plus a switch-off:

* ``kokkoniemi``: Kokkoniemi, Lehtomaki, Juntti, "A line-of-sight channel model for the 100-450 gigahertz
  frequency band", EURASIP JWCN 2021 (arXiv 2002.04918). Six water-vapour lines and a polynomial term,
  valid 100-450 GHz, pure torch (differentiable, any device).
* ``itu_p676``: ITU-R P.676 line-by-line model (1-1000 GHz) through the PyPI package ``itur`` (optional
  extra ``itu``; numpy, not differentiable).
* ``none``: kappa = 0.
"""

from __future__ import annotations

import math

import torch

from .constants import DB_PER_KM_TO_NEPER_PER_M, SPEED_OF_LIGHT

ABSORPTION_MODELS = ("kokkoniemi", "itu_p676", "none")
VALID_RANGE_HZ = {"kokkoniemi": (100e9, 450e9), "itu_p676": (1e9, 1000e9), "none": (0.0, math.inf)}

# Kokkoniemi et al. (2021), Table 1 / eqs. (6)-(13): line centres in 1/cm.
_KOKKONIEMI_LINES_CM = (3.96, 6.11, 10.84, 12.68, 14.65, 14.94)


def saturation_vapour_pressure_hpa(temperature_k, pressure_hpa):
    """Buck's saturation water-vapour pressure over water p_w [hPa] (Kokkoniemi et al. eq. 4).

    p_w = 6.1121 (1.0007 + 3.46e-6 p) exp(17.502 (T - 273.15) / (T - 32.18)), p in hPa, T in K.
    """
    exp = torch.exp if isinstance(temperature_k, torch.Tensor) else math.exp
    return 6.1121 * (1.0007 + 3.46e-6 * pressure_hpa) * exp(17.502 * (temperature_k - 273.15) / (temperature_k - 32.18))


def water_vapour_pressure_hpa(temperature_k, relative_humidity, pressure_hpa):
    """Partial water-vapour pressure e = (RH / 100) p_w(T, p) in hPa (RH in percent)."""
    return relative_humidity / 100.0 * saturation_vapour_pressure_hpa(temperature_k, pressure_hpa)


def water_vapour_density_g_m3(temperature_k, relative_humidity, pressure_hpa):
    """Water-vapour density rho = e T^-1 216.7 in g/m^3 (ITU-R P.453 eq. 4 inverted)."""
    return water_vapour_pressure_hpa(temperature_k, relative_humidity, pressure_hpa) * 216.7 / temperature_k


def kappa_to_db_per_km(kappa_per_m):
    """gamma [dB/km] from kappa [1/m] (power attenuation e^{-kappa d} = 10^{-gamma d / 1e4})."""
    return kappa_per_m / DB_PER_KM_TO_NEPER_PER_M


def db_per_km_to_kappa(gamma_db_km):
    """kappa [1/m] = gamma [dB/km] ln(10) / 1e4."""
    return gamma_db_km * DB_PER_KM_TO_NEPER_PER_M


def _kokkoniemi(frequency_hz: torch.Tensor, temperature_k, relative_humidity, pressure_hpa) -> torch.Tensor:
    """kappa(f) [1/m] = sum_i y_i(f, mu) + g(f, mu) (Kokkoniemi et al. 2021, eqs. 5-13)."""
    mu = water_vapour_pressure_hpa(temperature_k, relative_humidity, pressure_hpa) / pressure_hpa  # mixing ratio
    nu = frequency_hz / (100.0 * SPEED_OF_LIGHT)  # wavenumber [1/cm]
    one_minus = 1.0 - mu
    strengths = (
        5.159e-5 * one_minus * (-6.65e-5 * one_minus + 0.0159),
        0.1925 * mu * (0.135 * mu + 0.0318),
        0.2251 * mu * (0.1314 * mu + 0.0297),
        2.053 * mu * (0.1717 * mu + 0.0306),
        0.177 * mu * (0.0832 * mu + 0.0213),
        2.146 * mu * (0.1206 * mu + 0.0277),
    )
    widths = (
        (-2.09e-4 * one_minus + 0.05) ** 2,
        (0.4241 * mu + 0.0998) ** 2,  # 0.0998, not 0.0098 (the 183 GHz line would be ~40x too strong)
        (0.4127 * mu + 0.0932) ** 2,
        (0.5394 * mu + 0.0961) ** 2,
        (0.2615 * mu + 0.0668) ** 2,
        (0.3789 * mu + 0.0871) ** 2,
    )
    kappa = mu / 0.0157 * (2e-4 + 0.915e-112 * frequency_hz**9.42)  # continuum-like polynomial g(f)
    for a, b, centre in zip(strengths, widths, _KOKKONIEMI_LINES_CM):
        kappa = kappa + a / (b + (nu - centre) ** 2)
    return kappa


def _itu_p676(frequency_hz: torch.Tensor, temperature_k, relative_humidity, pressure_hpa) -> torch.Tensor:
    """kappa(f) [1/m] from ITU-R P.676 (annex 1, line-by-line) via ``itur.models.itu676.gamma_exact``."""
    try:
        from itur.models import itu676
    except ImportError as err:  # optional dependency
        raise ImportError(
            "absorption model 'itu_p676' needs the `itur` package: pip install 'ris_thz[itu]' (or itur>=0.4)"
        ) from err
    import numpy as np

    e_hpa = water_vapour_pressure_hpa(temperature_k, relative_humidity, pressure_hpa)
    rho = e_hpa * 216.7 / temperature_k
    dry_pressure = pressure_hpa - e_hpa  # itur's `p` is the DRY-air pressure; it adds e itself
    f_ghz = frequency_hz.detach().cpu().double().numpy() / 1e9
    gamma = itu676.gamma_exact(f_ghz, dry_pressure, rho, temperature_k)
    gamma = np.asarray(getattr(gamma, "value", gamma), dtype=np.float64).reshape(f_ghz.shape)
    return db_per_km_to_kappa(torch.as_tensor(gamma, device=frequency_hz.device))


def molecular_absorption(
    frequency_hz,
    *,
    model: str = "kokkoniemi",
    temperature_k: float = 296.0,
    relative_humidity: float = 50.0,
    pressure_hpa: float = 1013.25,
    allow_extrapolation: bool = False,
):
    r"""Molecular absorption coefficient :math:`\kappa(f)` of humid air (eq. modelthz3).

    The LoS amplitude attenuation over a distance d is :math:`H_{molec} = e^{-\frac{1}{2}\kappa(f) d}`
    (:func:`ris_thz.channel.absorption_loss`); in dB/km, :math:`\gamma = \kappa \cdot 10^4 / \ln 10`.

    Reference values (T = 296 K, RH = 50 %, p = 1013.25 hPa, Kokkoniemi): 120 GHz -> 1.759 dB/km
    (kappa = 4.05e-4 1/m), 340 GHz -> 6.444 dB/km.

    Args:
        frequency_hz: carrier frequency f in Hz, python float or tensor of any shape.
        model: ``"kokkoniemi"`` (100-450 GHz), ``"itu_p676"`` (1-1000 GHz, needs ``itur``) or ``"none"``.
        temperature_k: air temperature T in K.
        relative_humidity: relative humidity RH in percent (0-100).
        pressure_hpa: TOTAL air pressure p in hPa (the ITU model is given the dry part p - e).
        allow_extrapolation: evaluate outside the model's validity range instead of raising.

    Returns:
        kappa in 1/m: a python float for a float input, else a tensor of the input's shape
        (float64 for non-float inputs, else the input's dtype).

    Raises:
        ValueError: unknown ``model``, non-physical T/RH/p, or ``frequency_hz`` outside the model's range.
    """
    if model not in ABSORPTION_MODELS:
        raise ValueError(f"model: unknown absorption model {model!r}; allowed: {', '.join(ABSORPTION_MODELS)}")
    if not temperature_k > 0:
        raise ValueError(f"temperature_k: must be > 0 K, got {temperature_k}")
    if not 0 <= relative_humidity <= 100:
        raise ValueError(f"relative_humidity: must be in [0, 100] percent, got {relative_humidity}")
    if not pressure_hpa > 0:
        raise ValueError(f"pressure_hpa: must be > 0 hPa, got {pressure_hpa}")

    is_scalar = not isinstance(frequency_hz, torch.Tensor)
    f = torch.as_tensor(frequency_hz, dtype=torch.float64) if is_scalar else frequency_hz
    if not f.is_floating_point():
        f = f.double()
    low, high = VALID_RANGE_HZ[model]
    if bool((f <= 0).any()):
        raise ValueError(f"frequency_hz: must be > 0 Hz, got min {float(f.min()):.6g}")
    if not allow_extrapolation and bool(((f < low) | (f > high)).any()):
        raise ValueError(
            f"frequency_hz: model {model!r} is valid for {low / 1e9:g}-{high / 1e9:g} GHz, got "
            f"{float(f.min()) / 1e9:g}-{float(f.max()) / 1e9:g} GHz (allow_extrapolation=True; in a config scenario.absorption.allow_extrapolation=true)"
        )
    f64 = f.double()  # f^9.42 overflows float32: evaluate in float64, return the input's dtype
    if model == "none":
        kappa = torch.zeros_like(f64)
    elif model == "kokkoniemi":
        kappa = _kokkoniemi(f64, temperature_k, relative_humidity, pressure_hpa)
    else:
        kappa = _itu_p676(f64, temperature_k, relative_humidity, pressure_hpa)
    kappa = kappa.to(f.dtype)
    return float(kappa) if is_scalar else kappa
