"""The RIS element hardware the channels are served by: b-bit phase control and the phase-dependent reflection
amplitude. Only the parameters live here (the channel layer carries them on
:class:`~ris_thz.channel.container.Channels`); the reflection coefficient the RIS realises is
:func:`ris_thz.system.feasible_phases`.

Models:

* ``phase_bits`` b: every element takes one of the 2^b uniform phases 2 pi m / 2^b, m = 0 .. 2^b - 1
  (b = 0: continuous phase, the paper's model). Wu & Zhang, "Beamforming optimization for wireless network aided
  by intelligent reflecting surface with discrete phase shifts", IEEE TCOM 2020.
* ``amplitude``: ``ideal`` (|theta| = 1, the paper's model) or ``practical``, the phase-dependent amplitude
  beta(psi) = (1 - beta_min) ((sin(psi - phi) + 1) / 2)^alpha + beta_min of Abeywickrama, Zhang, Wu, Yuen,
  "Intelligent reflecting surface: practical phase shift model and beamforming optimization", IEEE TCOM 2020
  (their fit to a measured reflecting element: beta_min = 0.2, phi = 0.43 pi, alpha = 1.6, the defaults here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

AMPLITUDES = ("ideal", "practical")
MAX_PHASE_BITS = 8  # 256 levels: beyond it the quantisation loss (< 1e-4 dB) is below the float noise


@dataclass(frozen=True)
class RISHardware:
    """Phase resolution and amplitude model of every RIS element (the same for every RIS of the chain).

    Attributes:
        phase_bits: b, 0 = continuous phase; else one of 2^b uniform phases (short key ``phase_bits``).
        amplitude: ``ideal`` (|theta| = 1) or ``practical`` (Abeywickrama et al. 2020, short key ``ris_amplitude``).
        beta_min: minimum reflection amplitude of the practical model, in [0, 1] (dimensionless).
        phi_rad: phase (rad) at which beta is maximal minus pi / 2: beta(phi - pi / 2) = beta_min.
        alpha: steepness of the practical model (>= 0; 0 gives beta = 1 everywhere).
    """

    phase_bits: int = 0
    amplitude: str = "ideal"
    beta_min: float = 0.2
    phi_rad: float = 0.43 * math.pi
    alpha: float = 1.6

    def __post_init__(self) -> None:
        validate_ris_hardware(self.phase_bits, self.amplitude, self.beta_min, self.phi_rad, self.alpha)

    @property
    def is_ideal(self) -> bool:
        """Continuous phases at unit amplitude: the feasible set of the paper (eq. BD_1)."""
        return self.phase_bits == 0 and self.amplitude == "ideal"


def validate_ris_hardware(phase_bits, amplitude, beta_min, phi_rad, alpha) -> None:
    """One-line ValueErrors naming the scenario fields (``phase_bits`` and ``ris_amplitude`` are also the short
    top-level keys; the config layer maps the others to ``scenario.<field>``)."""
    if isinstance(phase_bits, bool) or not isinstance(phase_bits, int) or not 0 <= phase_bits <= MAX_PHASE_BITS:
        raise ValueError(f"phase_bits: must be an integer in [0, {MAX_PHASE_BITS}] (0 = continuous phase), "
                         f"got {phase_bits!r}")
    if amplitude not in AMPLITUDES:
        raise ValueError(f"ris_amplitude: expected one of {list(AMPLITUDES)}, got {amplitude!r}")
    for key, value, lo, hi in (("ris_beta_min", beta_min, 0.0, 1.0), ("ris_alpha", alpha, 0.0, math.inf),
                               ("ris_phi_rad", phi_rad, -math.inf, math.inf)):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not ok or not lo <= value <= hi:
            rng = f"[{lo:g}, {hi:g}]" if math.isfinite(hi) else (f">= {lo:g}" if math.isfinite(lo) else "finite")
            raise ValueError(f"{key}: must be a number {rng}, got {value!r}")


IDEAL = RISHardware()  # the paper's element: continuous phase, unit amplitude


def hardware_from_scenario(cfg) -> RISHardware:
    """The :class:`RISHardware` of a :class:`~ris_thz.channel.config.ScenarioConfig` (fields ``phase_bits``,
    ``ris_amplitude``, ``ris_beta_min``, ``ris_phi_rad``, ``ris_alpha``); :data:`IDEAL` when they are the defaults."""
    hw = RISHardware(phase_bits=getattr(cfg, "phase_bits", 0), amplitude=getattr(cfg, "ris_amplitude", "ideal"),
                     beta_min=getattr(cfg, "ris_beta_min", 0.2), phi_rad=getattr(cfg, "ris_phi_rad", 0.43 * math.pi),
                     alpha=getattr(cfg, "ris_alpha", 1.6))
    return IDEAL if hw.is_ideal else hw
