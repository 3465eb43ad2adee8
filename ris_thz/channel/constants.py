"""Physical constants and unit conversions shared by the channel models (SI units)."""

from __future__ import annotations

import math

SPEED_OF_LIGHT = 299_792_458.0  # c [m/s]
THERMAL_NOISE_PSD_DBM_HZ = -174.0  # k T_0 at T_0 = 290 K [dBm/Hz]
DB_PER_KM_TO_NEPER_PER_M = math.log(10.0) / 1e4  # kappa [1/m] = gamma [dB/km] * ln(10) / 1e4


def wavelength(frequency_hz: float) -> float:
    """lambda = c / f in m."""
    if frequency_hz <= 0:
        raise ValueError(f"frequency_hz: must be > 0 (Hz), got {frequency_hz}")
    return SPEED_OF_LIGHT / frequency_hz


def db_to_linear(value_db):
    """Power ratio 10^(x/10)."""
    return 10.0 ** (value_db / 10.0)


def linear_to_db(value):
    """10 log10(x) of a power ratio (python float or tensor)."""
    if isinstance(value, (int, float)):
        return 10.0 * math.log10(value)
    return 10.0 * value.log10()


def dbm_to_watt(value_dbm):
    """P [W] = 10^((P [dBm] - 30) / 10)."""
    return 10.0 ** ((value_dbm - 30.0) / 10.0)
