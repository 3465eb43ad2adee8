"""The channel's ranges as the apps check them before anything runs: the scenario's physical ranges (power,
carrier, noise figure, the shortest distance the geometry supports), NaN / inf in every float, the CSI error and
the RIS hardware short keys. Each check reads a composed config through :class:`ris_thz.schema.Checks`, so its
message names the key the user typed; :func:`ris_thz.channel.validate_scenario` holds the model's own rules."""

from __future__ import annotations

import dataclasses
import math
import re

from ..schema import ABSENT, Checks
from .config import AbsorptionConfig, ScenarioConfig
from .csi import CSI_MODELS


# scenario floats that may be +inf: pure line of sight (rician_k_* = .inf) and a fully blocked direct link
_SCENARIO_INF_OK = {"rician_k_h", "rician_k_g", "rician_k_w", "direct_blockage_db"}


def check_csi(c: Checks) -> None:
    """``csi_nmse`` (``csi.nmse``: a finite number in [0, 100], linear) and ``csi.model`` (gaussian | cascaded)."""
    c.number("csi.nmse", lo=0, hi=CSI_NMSE_MAX, note="linear NMSE, 0 = perfect CSI; 100 = +20 dB, an estimate that "
             "is all error")
    model = c.value("csi.model")
    if model is not ABSENT and model not in CSI_MODELS:
        raise ValueError(f"csi.model: expected one of {list(CSI_MODELS)}, got {model!r}")


def check_ris_hardware_knobs(c: Checks) -> None:
    """``phase_bits`` (integer 0..8) and ``ris_amplitude`` (ideal | practical)."""
    from .ris_hardware import AMPLITUDES, MAX_PHASE_BITS

    c.number("phase_bits", lo=0, hi=MAX_PHASE_BITS, integer=True, note="0 = continuous phase")
    amp = c.value("ris_amplitude")
    if amp is not ABSENT and amp not in AMPLITUDES:
        raise ValueError(f"ris_amplitude: expected one of {list(AMPLITUDES)}, got {amp!r}")


# Physical ranges: a value outside them is refused before anything runs, naming the key (it was blamed
# on training -- "training diverged at step 1" -- or on a solver's numerical breakdown).
# P_t: 1 MW (90 dBm) is generous -- a THz transmitter delivers mW to W, a macro-cell BS ~100 W -- and keeps
# P_t |h|^2 / sigma^2 far inside float32 (tx_power_w=1e308 is inf in the float32 env and every reward NaN).
TX_POWER_MAX_W = 1e6


TX_POWER_TEXT = "a finite number <= 1e6 (W; 1e6 W = 90 dBm, a THz transmitter gives mW to W)"


# CSI error NMSE, linear: 100 = +20 dB, an error 100 times the channel's power; beyond that the estimate carries
# no information (and csi_nmse=1e300 overflows the float32 estimate).
CSI_NMSE_MAX = 100


# The carrier: 1 GHz .. 10 THz. Below 1 GHz a wavelength exceeds 30 cm, so a 2-lambda-spaced RIS spans metres and
# the near-field geometry (arrays small against the link) breaks down; above 10 THz is the infrared (no
# absorption model). The absorption models narrow it further (kokkoniemi: 100-450 GHz, itu_p676: 1-1000 GHz)
# unless scenario.absorption.allow_extrapolation=true.
FREQUENCY_RANGE_HZ = (1e9, 1e13)


FREQUENCY_TEXT = "a finite number in [1e9, 1e13] (Hz, 1 GHz .. 10 THz)"


# Receiver noise figure, dB: real THz receivers have 5-20 dB; +-100 dB (10 orders of magnitude of noise power
# either way) is a sanity range -- below 0 dB is warned about, beyond it the noise power leaves any meaning.
NOISE_FIGURE_RANGE_DB = (-100, 100)


# The shortest BS -> user-cluster distance d (``distance`` / evaluate's ``distances``, m) the geometry supports
# (ris_thz.channel.geometry): the BS sits at the origin facing +x, the users are uniform in a disk of radius
# scenario.user_spread_m around (d, 0, 0), so d >= user_spread_m keeps every user in front of the BS (x > 0; the
# draws' radius is < user_spread_m); the RISs sit ris_offset_m off the BS-user line (chain) or ends_offset_m
# behind the BS and the user centre (ends), whatever d is. And never below 0.1 m: the per-element Friis model with
# exact (spherical) distances needs every link many wavelengths long and longer than the arrays (0.1 m = 40
# lambda at 120 GHz; an 8 x 16 RIS at 2 lambda spans 8 cm). The paper's figures use d = 1 .. 20 m.
MIN_DISTANCE_M = 0.1


def check_physical(c: Checks, path: str, *, lo: float | None = None, hi: float | None = None,
                    requirement: str) -> None:
    """A finite number at ``path`` outside [lo, hi] refused (``requirement`` says the range); values that are
    not finite numbers are left to the checks that name them (:meth:`Checks.number`)."""
    value = c.value(path)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        c.fail(path, requirement, value)


def min_distance_m(c: Checks) -> tuple[float, str]:
    """(the shortest ``distance`` the geometry supports, m; why) for the composed scenario: see MIN_DISTANCE_M."""
    spread = c.value("scenario.user_spread_m")
    spread = float(spread) if isinstance(spread, (int, float)) and not isinstance(spread, bool) else 0.0
    if math.isfinite(spread) and spread > MIN_DISTANCE_M:
        return spread, (f"m; the users' disk, radius {c.key('scenario.user_spread_m')}={spread:g} m, must lie in "
                        "front of the BS")
    return MIN_DISTANCE_M, "m; the per-element near-field model needs links of many wavelengths"


def check_distance_minimum(c: Checks, path: str) -> None:
    """``scenario.distance_m`` (the ``distance`` knob) >= :func:`min_distance_m`; geometric scenarios only."""
    value = c.value(path)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return  # the finiteness checks name it
    lo, why = min_distance_m(c)
    if value < lo:
        c.fail(path, f"a finite number >= {lo:g} ({why})", value)


def check_scenario(c: Checks) -> None:
    """NaN / inf in every float of the scenario, the ranges the channel model does not check itself, then
    :func:`ris_thz.channel.validate_scenario` (its field names mapped to the keys the user typed)."""

    def floats(schema, prefix):
        for f in dataclasses.fields(schema):  # annotations as strings (PEP 563) or as types
            if "float" in (f.type if isinstance(f.type, str) else repr(f.type)):
                yield f"{prefix}{f.name}", f.name

    for path, name in [*floats(ScenarioConfig, "scenario."), *floats(AbsorptionConfig, "scenario.absorption.")]:
        c.number(path, inf=name in _SCENARIO_INF_OK)
    c.number("scenario.ris_rows", lo=1, integer=True, none=True)
    c.seed("scenario.layout_seed")
    kind = c.value("scenario.kind")
    if kind != "iid":
        c.number("scenario.absorption.temperature_k", lo=0, lo_open=True)
        c.number("scenario.absorption.relative_humidity", lo=0, hi=100)
        c.number("scenario.absorption.pressure_hpa", lo=0, lo_open=True)
        check_physical(c, "scenario.tx_power_w", hi=TX_POWER_MAX_W, requirement=TX_POWER_TEXT)
        if isinstance(c.value("scenario.frequency_hz"), (int, float)) and c.value("scenario.frequency_hz") > 0:
            check_physical(c, "scenario.frequency_hz", lo=FREQUENCY_RANGE_HZ[0], hi=FREQUENCY_RANGE_HZ[1],
                            requirement=FREQUENCY_TEXT)  # <= 0: validate_scenario's "must be > 0"
        lo, hi = NOISE_FIGURE_RANGE_DB
        c.number("scenario.noise_figure_db", lo=lo, hi=hi, note="dB; real receivers have 5-20 dB")
        check_distance_minimum(c, "scenario.distance_m")
        if c.value("scenario.user_layout") == "cell":  # every user on its own at x >= cell_min_m
            check_physical(c, "scenario.cell_min_m", lo=MIN_DISTANCE_M,
                            requirement=f"a finite number >= {MIN_DISTANCE_M:g} (m; the per-element near-field model "
                                        "needs links of many wavelengths)")
        nf = c.value("scenario.noise_figure_db")
        if isinstance(nf, (int, float)) and nf < 0:
            c.warn("scenario.noise_figure_db", f"{nf:g} dB < 0 dB is a receiver better than noiseless "
                                               f"(the SNR rises by {-nf:g} dB)")
    from .scenario import validate_scenario

    try:
        validate_scenario(c.value("scenario"))
    except ValueError as err:
        text = str(err)
        field_name, sep, rest = text.partition(": ")
        if sep and re.fullmatch(r"[A-Za-z_][\w.]*", field_name):
            raise ValueError(f"{c.key('scenario.' + field_name)}: {rest}") from None
        raise
