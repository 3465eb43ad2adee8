"""THz channel physics and scenario sampling (paper Section II.A and V.A).

Entry point: :func:`sample_channels` (``cfg.kind`` = ``geometric`` | ``iid`` | ``file`` | ``raytraced``) returning
:class:`Channels`; channel-set files (any source, one layout): :mod:`.io`.
Building blocks, one function per equation: :func:`molecular_absorption` (kappa), :func:`spreading_loss`,
:func:`absorption_loss`, :func:`los_gain` (eqs. modelthz2-3), :func:`element_gain` (RIS element models),
:func:`rician_fading` (eq. sys_11), :func:`multiray_nlos` (eqs. modelthz1, 4-5).
"""

from .absorption import (
    ABSORPTION_MODELS,
    db_per_km_to_kappa,
    kappa_to_db_per_km,
    molecular_absorption,
    saturation_vapour_pressure_hpa,
    water_vapour_density_g_m3,
)
from .config import AbsorptionConfig, ScenarioConfig, as_scenario_config
from .constants import SPEED_OF_LIGHT, wavelength
from .container import Channels
from .fading import carrier_phase, link_amplitude, rician_fading, rician_weights
from .geometry import Layout, draw_user_positions, link_geometry, ris_shape, scenario_layout, upa_positions, ula_positions
from .iid import sample_iid_channels
from .multiray import draw_scatterers, fresnel_reflection_te, multiray_nlos, rayleigh_roughness, reflection_coefficient
from .pathloss import (
    ELEMENT_MODELS,
    absorption_loss,
    element_gain,
    free_space_path_loss_db,
    los_gain,
    noise_power_w,
    spreading_loss,
)
from .random import complex_normal, make_generator
from .scenario import absorption_coefficient, sample_channels, scenario_noise_power_w, tx_power_w, validate_scenario

__all__ = [
    "ABSORPTION_MODELS", "AbsorptionConfig", "Channels", "ELEMENT_MODELS", "Layout", "SPEED_OF_LIGHT",
    "ScenarioConfig", "absorption_coefficient", "as_scenario_config", "absorption_loss", "carrier_phase", "complex_normal",
    "db_per_km_to_kappa", "draw_scatterers", "draw_user_positions", "element_gain", "free_space_path_loss_db",
    "fresnel_reflection_te", "kappa_to_db_per_km", "link_amplitude", "link_geometry", "los_gain",
    "make_generator", "molecular_absorption", "multiray_nlos", "noise_power_w", "rayleigh_roughness",
    "reflection_coefficient", "rician_fading", "rician_weights", "ris_shape", "sample_channels",
    "sample_iid_channels", "saturation_vapour_pressure_hpa", "scenario_layout", "scenario_noise_power_w",
    "spreading_loss", "tx_power_w", "ula_positions", "upa_positions", "validate_scenario", "wavelength",
    "water_vapour_density_g_m3",
]

# imperfect CSI: what the BS knows of the channels
from .csi import CSI_MODELS, CSIConfig, estimate_channels, estimate_for  # noqa: E402

__all__ += ["CSI_MODELS", "CSIConfig", "estimate_channels", "estimate_for"]

# channel-set files and the scenario kinds that read them (file, raytraced; registered on import)
from . import sources  # noqa: E402,F401
from .io import ChannelSet, ChannelSetConfig, load_channel_set, save_channel_set  # noqa: E402

__all__ += ["ChannelSet", "ChannelSetConfig", "load_channel_set", "save_channel_set"]
