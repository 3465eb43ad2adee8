"""Scenario schema: geometry, element model, blockage, fading and absorption (one dataclass, Hydra group
``scenario``). Top-level short keys (``hop``, ``users``, ``antennas``, ``ris_elements``, ``tx_power_w``,
``rician_k``, ``distance``) are interpolated into it by the YAML presets in ``conf/scenario/``.

:func:`ris_thz.channel.validate_scenario` checks a config and names the offending field."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

from ..schema import from_mapping
from .io import ChannelSetConfig
from .raytrace.config import RaytraceConfig
from .network import NetworkConfig


@dataclass
class AbsorptionConfig:
    """Molecular absorption kappa(f) (paper's alpha_molec, eq. modelthz3)."""

    model: str = "kokkoniemi"  # kokkoniemi (100-450 GHz) | itu_p676 (needs the `itu` extra) | none
    temperature_k: float = 296.0  # K
    relative_humidity: float = 50.0  # percent
    pressure_hpa: float = 1013.25  # total pressure, hPa
    allow_extrapolation: bool = False  # evaluate the model outside its validity range instead of raising


@dataclass
class ScenarioConfig:
    """One channel distribution. Units: Hz, m, W, dB as the names say."""

    name: str = "paper"
    kind: str = "geometric"  # geometric (THz physics, a RIS chain) | iid (unit path loss, CN(0,1) links, given SNR) | network (R RISs deployed as a graph, scenario.network) | file (a channel-set file, scenario.path) | raytraced (Sionna RT, scenario.raytrace)
    path: Optional[str] = None  # file: the channel-set file to read (ris_thz.channel.io); raytraced: its cache file (null: runs/.cache/raytrace/<config hash>.npz)
    channel_set: ChannelSetConfig = field(default_factory=ChannelSetConfig)  # file / raytraced: the train / held-out split of the file
    raytrace: RaytraceConfig = field(default_factory=RaytraceConfig)  # raytraced only: scene, device positions, tracer options
    num_hops: int = 2  # I (0 = no RIS)
    users: int = 4  # K
    antennas: int = 8  # M
    ris_elements: int = 64  # N_i (the same for every RIS)
    ris_rows: Optional[int] = None  # UPA rows; None -> the most square factorisation of N_i (8 x 8, 8 x 16)
    tx_power_w: float = 10.0  # P_t
    snr_db: float = 30.0  # iid only: P_t / sigma^2 in dB (sigma^2 = 1, so P_t = 10^(snr_db / 10) W)
    # iid only: draw the direct BS-user links w_k ~ CN(0, I_M) (true) or set w = 0 exactly (false: the
    # RIS-only setting of Huang et al. 2020, y_k = g_k^T Phi H F s + n_k). Dimensionless switch; H and g are
    # the same draws either way (w is drawn last and then zeroed), so the two settings pair channel by channel.
    # Geometric scenarios block the direct link with blockage_probability = 1 instead.
    direct_link: bool = True
    frequency_hz: float = 120e9
    bandwidth_hz: float = 12e9
    noise_psd_dbm_hz: float = -174.0
    noise_figure_db: float = 0.0  # not given by the paper
    distance_m: float = 10.0  # d: BS -> user-cluster distance (the figures' "transmission distance")
    element_spacing_wl: float = 2.0  # RIS UPA element spacing in wavelengths (paper: 2 lambda); also the aperture element side
    bs_spacing_wavelengths: float = 0.5  # BS ULA antenna spacing in wavelengths (paper: not stated; lambda/2, no grating lobes; 2.0 = the former default)
    element_model: str = "isotropic"  # isotropic (paper's per-hop Friis) | aperture | cos_q
    cos_q_exponent: float = 3.0  # cos_q only: pattern cos^q, directivity 2(q+1) (q = 3 -> 8, Tang et al.)
    placement: str = "chain"  # chain (RISs along BS -> users) | random_disk | ends (RIS 1 behind the BS, RIS I behind the users)
    disk_diameter_m: float = 100.0  # random_disk only: RISs uniform in this disk around the BS-user midpoint
    layout_seed: int = 0  # random_disk only: RIS positions are fixed infrastructure, drawn from this seed
    ris_offset_m: float = 2.0  # chain (and the middle RISs of ends, I > 2): lateral offset from the BS-user line (alternating sides), m
    ends_offset_m: float = 1.0  # ends only: RIS 1 this far behind the BS, RIS I this far behind the user centre, m (> 0)
    ris_facing: str = "bisector"  # bisector (normal halves prev/next directions) | previous (faces prev node)
    user_spread_m: float = 1.0  # cluster: users uniform in a disk of this radius around the user centre; cell: lateral half-width, m
    # cluster: the K users in one disk around the user centre (d, 0, 0); cell: every user on its own, BS distance
    # uniform in [cell_min_m, cell_max_m] along the BS -> user-centre axis, lateral offset uniform in
    # +-user_spread_m (one policy for users at different distances; the RISs stay where distance_m puts them)
    user_layout: str = "cluster"
    cell_min_m: float = 2.0  # cell only: nearest user distance from the BS, m
    cell_max_m: float = 20.0  # cell only: farthest user distance from the BS, m
    user_positions: str = "per_sample"  # per_sample (new drop per realisation) | per_batch (one drop per call)
    direct_blockage_db: float = 0.0  # extra attenuation of every direct BS-user link, dB (>= 0)
    extra_loss_db: float = 0.0  # receiver-side loss on every path into a user (g_k and w_k), dB (>= 0); = a higher noise figure
    blockage_probability: float = 0.0  # probability that a user's direct link is blocked entirely (w_k = 0)
    rician_k_h: float = 1.0  # K_H (eq. sys_11), linear; .inf = pure LoS
    rician_k_g: float = 1.0  # K_g
    rician_k_w: float = 1.0  # K_w
    # RIS element hardware (ris_thz.channel.ris_hardware): phase_bits = b (0 = continuous phase, the
    # paper's model; else 2^b uniform phases), ris_amplitude = ideal (|theta| = 1) | practical (Abeywickrama et
    # al., IEEE TCOM 2020: beta(psi) = (1 - beta_min) ((sin(psi - phi) + 1) / 2)^alpha + beta_min).
    phase_bits: int = 0
    ris_amplitude: str = "ideal"
    ris_beta_min: float = 0.2  # practical only: minimum amplitude, in [0, 1]
    ris_phi_rad: float = 1.350884841043611  # practical only: phi = 0.43 pi rad
    ris_alpha: float = 1.6  # practical only: steepness, >= 0
    small_scale: str = "rician"  # rician (eq. sys_11) | multiray (eqs. modelthz1, modelthz4-5)
    num_scatterers: int = 3  # multiray: scattered rays per link (M_rays)
    scatterer_refractive_index: float = 2.24  # multiray: real part n' of the scatterer material (plaster)
    scatterer_extinction: float = 0.025  # multiray: extinction n'' (n = n' - j n'')
    scatterer_roughness_m: float = 0.05e-3  # multiray: Rayleigh roughness sigma, m
    wavefront: str = "spherical"  # spherical (exact per-element distances) | planar (far field)
    absorption: AbsorptionConfig = field(default_factory=AbsorptionConfig)
    dtype: str = "complex64"  # complex64 | complex128
    # Wideband OFDM (ris_thz.channel.wideband): S subcarriers across bandwidth_hz around frequency_hz;
    # 1 = the narrowband model (every number as before). S > 1: channels fold the subcarriers into the batch
    # (row b * S + s), Channels.meta["subcarriers"] = S. Geometric scenarios only.
    subcarriers: int = 1
    # True-time-delay RIS elements: element n delays by tau_n, so its phase at f_s is the one at f_c
    # scaled by f_s / f_c (no beam squint; ris_thz.system.true_time_delay_phases). Env / learners with
    # subcarriers > 1 and ideal hardware; false = frequency-flat phase shifters (the paper's RIS).
    ris_ttd: bool = False
    delay_spread_s: float = 0.0  # rms delay spread of the NLoS taps (exponential power delay profile), s; 0 = flat NLoS
    # Every RIS normal turned about the vertical by this angle from its ris_facing / placement direction, degrees
    # in [-80, 80]: a tilted surface must steer (by ~2 x tilt) instead of acting as a specular mirror (beam
    # squint grows with the steering angle). 0 = as before.
    ris_tilt_deg: float = 0.0
    # kind=network only: the RIS deployment, its links and the signal model's reflections (ris_thz.channel.network)
    network: NetworkConfig = field(default_factory=NetworkConfig)


def as_scenario_config(cfg, **changes) -> ScenarioConfig:
    """A :class:`ScenarioConfig` from a ScenarioConfig or a mapping of its fields (a dict, or a composed config
    node read key by key, its interpolations resolved), with optional field ``changes`` (e.g. ``distance_m=5.0``).

    Missing keys take the schema defaults; unknown keys and wrongly typed values raise ValueError naming the field
    (:func:`ris_thz.schema.from_mapping`). A ScenarioConfig costs one isinstance check: convert once at the app
    boundary and pass the dataclass on.
    """
    if not isinstance(cfg, ScenarioConfig):
        cfg = from_mapping(ScenarioConfig, cfg, prefix="scenario")
    return dataclasses.replace(cfg, **changes) if changes else cfg
