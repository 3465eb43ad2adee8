"""The entry point the rest of ris_thz uses: ``sample_channels(cfg, batch_size)`` -> :class:`Channels`.

What is random and when (for ``kind="geometric"``):

* BS and RIS positions: fixed per scenario. ``chain`` is deterministic; ``random_disk`` draws from
  ``cfg.layout_seed`` (not from ``generator``), so every call sees the same deployment.
* User positions: redrawn per sample (``user_positions="per_sample"``) or once per call (``"per_batch"``) from
  ``generator``.
* Small-scale fading (Rician NLoS or the multiray scatterers) and the per-user blockage draw: per sample, from
  ``generator``.

Hops are processed in a loop over I (a handful); samples, users and elements are batched.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, NamedTuple

import torch

from .absorption import ABSORPTION_MODELS, molecular_absorption
from .config import as_scenario_config
from .container import Channels, concat_channels
from .geometry import PLACEMENTS, RIS_FACINGS, USER_LAYOUTS, USER_POSITIONS, WAVEFRONTS, ris_shape
from .iid import sample_iid_channels
from .pathloss import ELEMENT_MODELS, noise_power_w, receiver_loss
from .random import draw_device
from .ris_hardware import hardware_from_scenario

KINDS = ("geometric", "iid", "network")


class ExternalKind(NamedTuple):
    """A scenario kind whose channels come from elsewhere: ``validate(cfg)`` checks its own fields (after the
    sizes), ``sample(cfg, batch_size, split=, generator=, device=) -> Channels`` serves them."""

    validate: Callable
    sample: Callable


# kind -> ExternalKind, registered by the module that implements it (ris_thz.channel.sources: file, raytraced)
EXTERNAL_KINDS: dict[str, ExternalKind] = {}
SMALL_SCALE_MODELS = ("rician", "multiray")
DTYPES = {"complex64": torch.complex64, "complex128": torch.complex128}


def _choice(name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{name}: unknown value {value!r}; allowed: {', '.join(map(str, allowed))}")


def _check(name: str, ok: bool, requirement: str, value) -> None:
    if not ok:
        raise ValueError(f"{name}: must be {requirement}, got {value!r}")


IID_FIELDS = {"name", "kind", "num_hops", "users", "antennas", "ris_elements", "snr_db", "direct_link", "dtype",
              "bandwidth_hz"}  # what kind=iid reads (bandwidth_hz: throughput = bandwidth x sum rate)
GEOMETRIC_ONLY_SKIPPED = {"snr_db"}  # what kind=geometric never reads
SOURCE_ONLY_FIELDS = {"path", "channel_set", "raytrace"}  # what only kind=file / raytraced read
# The RIS element hardware acts for both kinds (feasible_phases, ris_thz.channel.ris_hardware).
IID_FIELDS |= {"phase_bits", "ris_amplitude", "ris_beta_min", "ris_phi_rad", "ris_alpha"}


def _check_unused_fields(cfg) -> None:
    """Every scenario key acts or is refused: a field the scenario's kind never reads must keep its default."""
    from .config import ScenarioConfig

    every = {f.name for f in dataclasses.fields(ScenarioConfig)}
    check_unread_fields(cfg, every - SOURCE_ONLY_FIELDS, "it acts with scenario.kind=file or raytraced only")
    if cfg.kind == "iid":
        check_unread_fields(cfg, IID_FIELDS, "it acts in geometric scenarios only (scenario=paper, ...); iid "
                                             "channels are CN(0, 1) with snr_db")
    else:
        check_unread_fields(cfg, every - GEOMETRIC_ONLY_SKIPPED,
                            "it acts with scenario=iid only; geometric scenarios set the SNR through tx_power_w "
                            "and the link budget")


def check_unread_fields(cfg, read_fields, hint: str) -> None:
    """ValueError naming the first scenario field outside ``read_fields`` that differs from its default."""
    from .config import ScenarioConfig

    for field in (f for f in dataclasses.fields(ScenarioConfig) if f.name not in read_fields):
        default = field.default if field.default is not dataclasses.MISSING else field.default_factory()
        if getattr(cfg, field.name) != default:
            raise ValueError(f"{field.name}: has no effect for kind={cfg.kind} ({hint}); drop the override, got "
                             f"{getattr(cfg, field.name)!r}")


def validate_scenario(cfg) -> None:
    """Raise ValueError naming the first invalid field of a ScenarioConfig (or a mapping of its fields)."""
    cfg = as_scenario_config(cfg)
    _choice("kind", cfg.kind, (*KINDS, *EXTERNAL_KINDS))
    _choice("dtype", cfg.dtype, DTYPES)
    for name in ("num_hops",):
        _check(name, int(getattr(cfg, name)) >= 0, "an integer >= 0", getattr(cfg, name))
    for name in ("users", "antennas", "ris_elements"):
        _check(name, int(getattr(cfg, name)) >= 1, "an integer >= 1", getattr(cfg, name))
    ris_shape(cfg.ris_elements, cfg.ris_rows)  # rows x cols must tile N_i
    hardware_from_scenario(cfg)  # phase_bits, ris_amplitude, ris_beta_min, ris_phi_rad, ris_alpha
    if cfg.kind in EXTERNAL_KINDS:  # channels from elsewhere: the kind checks its own fields
        return EXTERNAL_KINDS[cfg.kind].validate(cfg)
    _check_unused_fields(cfg)
    if cfg.kind == "iid":
        return
    _check("direct_link", bool(cfg.direct_link), "true for kind=geometric (block the direct link with "
           "blockage_probability=1 there)", cfg.direct_link)
    for name in ("tx_power_w", "frequency_hz", "bandwidth_hz", "distance_m", "element_spacing_wl",
                 "bs_spacing_wavelengths", "ends_offset_m"):
        _check(name, getattr(cfg, name) > 0, "> 0", getattr(cfg, name))
    for name in ("disk_diameter_m", "user_spread_m", "direct_blockage_db", "extra_loss_db", "scatterer_roughness_m",
                 "rician_k_h", "rician_k_g", "rician_k_w", "cos_q_exponent", "scatterer_extinction"):
        _check(name, getattr(cfg, name) >= 0, ">= 0", getattr(cfg, name))
    _check("blockage_probability", 0 <= cfg.blockage_probability <= 1, "in [0, 1]", cfg.blockage_probability)
    _check("num_scatterers", int(cfg.num_scatterers) >= 0, "an integer >= 0", cfg.num_scatterers)
    _check("scatterer_refractive_index", cfg.scatterer_refractive_index >= 1, ">= 1", cfg.scatterer_refractive_index)
    _choice("element_model", cfg.element_model, ELEMENT_MODELS)
    _choice("placement", cfg.placement, PLACEMENTS)
    _choice("ris_facing", cfg.ris_facing, RIS_FACINGS)
    _choice("user_positions", cfg.user_positions, USER_POSITIONS)
    _choice("user_layout", cfg.user_layout, USER_LAYOUTS)
    _check("cell_min_m", math.isfinite(cfg.cell_min_m) and cfg.cell_min_m > 0, "a finite number > 0 (m)", cfg.cell_min_m)
    _check("cell_max_m", math.isfinite(cfg.cell_max_m) and cfg.cell_max_m >= cfg.cell_min_m,
           f"a finite number >= cell_min_m = {cfg.cell_min_m:g} (m)", cfg.cell_max_m)
    _choice("small_scale", cfg.small_scale, SMALL_SCALE_MODELS)
    _choice("wavefront", cfg.wavefront, WAVEFRONTS)
    _choice("absorption.model", cfg.absorption.model, ABSORPTION_MODELS)
    _validate_wideband(cfg)
    _validate_network_hook(cfg)


def _validate_network_hook(cfg) -> None:
    """kind=network: its deployment (:func:`.network.validate_network`); other kinds: ``network`` at its default."""
    from .network import NetworkConfig, validate_network

    if cfg.kind == "network":
        validate_network(cfg)
    elif cfg.network != NetworkConfig():
        raise ValueError(f"network: has no effect for kind={cfg.kind} (it acts with kind=network only); drop the "
                         f"override, got {cfg.network!r}")


def _validate_wideband(cfg) -> None:
    """The wideband keys: ``subcarriers`` S >= 1, ``delay_spread_s`` >= 0, the band inside (0, 2 f_c)."""
    _check("subcarriers", int(cfg.subcarriers) == cfg.subcarriers and int(cfg.subcarriers) >= 1,
           "an integer >= 1 (1 = narrowband)", cfg.subcarriers)
    _check("delay_spread_s", math.isfinite(cfg.delay_spread_s) and cfg.delay_spread_s >= 0,
           "a finite number >= 0 (s)", cfg.delay_spread_s)
    _check("ris_tilt_deg", -80 <= cfg.ris_tilt_deg <= 80, "in [-80, 80] (degrees)", cfg.ris_tilt_deg)
    _check("ris_ttd", not cfg.ris_ttd or int(cfg.subcarriers) > 1,
           "true only with subcarriers > 1 (at one frequency a true-time-delay RIS is a phase shifter)", cfg.ris_ttd)
    if int(cfg.subcarriers) > 1:
        _check("bandwidth_hz", cfg.bandwidth_hz < 2 * cfg.frequency_hz,
               f"< 2 frequency_hz = {2 * cfg.frequency_hz:g} Hz with subcarriers > 1", cfg.bandwidth_hz)


def tx_power_w(cfg) -> float:
    """P_t in W for the solvers: ``cfg.tx_power_w`` (geometric) or 10^(snr_db / 10) with sigma^2 = 1 (iid)."""
    cfg = as_scenario_config(cfg)
    if cfg.kind == "iid":
        return 10.0 ** (cfg.snr_db / 10.0)
    return float(cfg.tx_power_w)


def scenario_noise_power_w(cfg) -> float:
    """sigma_n^2 in W: 1 for ``iid``, else -174 dBm/Hz + 10 log10(bandwidth) + noise figure."""
    cfg = as_scenario_config(cfg)
    if cfg.kind == "iid":
        return 1.0
    return noise_power_w(cfg.bandwidth_hz, cfg.noise_psd_dbm_hz, cfg.noise_figure_db)


def absorption_coefficient(cfg) -> float:
    """kappa(f_c) in 1/m for the scenario's carrier and atmosphere."""
    a = cfg.absorption
    return molecular_absorption(
        float(cfg.frequency_hz),
        model=a.model,
        temperature_k=a.temperature_k,
        relative_humidity=a.relative_humidity,
        pressure_hpa=a.pressure_hpa,
        allow_extrapolation=bool(a.allow_extrapolation),
    )


def sample_channels(
    cfg, batch_size: int, *, generator: torch.Generator | None = None, device=None, split: str = "train"
) -> Channels:
    """Draw ``batch_size`` channel realisations of the scenario ``cfg``.

    Args:
        cfg: :class:`ris_thz.channel.ScenarioConfig`, or a mapping with a subset of its fields
            (interpolations resolved, missing fields from the schema defaults).
        batch_size: B >= 1.
        generator: seeded stream (:func:`make_generator`); the draws happen on its device, then move to ``device``.
        device: output device (default: the generator's device, else CPU).
        split: ``train`` (a training draw) or ``heldout`` (the evaluation set); only the kinds that serve a
            fixed channel set (``file``, ``raytraced``: :mod:`ris_thz.channel.sources`) read it.

    Returns:
        :class:`Channels` with ``H`` (I tensors [B, N_i, N_{i-1}]), ``g`` [B, K, N_I], ``w`` [B, K, M] of
        ``cfg.dtype`` and ``noise_power`` sigma_n^2 in W (1 for ``iid``: use :func:`tx_power_w` for P_t).
    """
    cfg = as_scenario_config(cfg)
    validate_scenario(cfg)
    _check("batch_size", int(batch_size) >= 1, "an integer >= 1", batch_size)
    if device is None:
        device = draw_device(generator, torch.device("cpu"))
    device = torch.device(device)
    if cfg.kind in EXTERNAL_KINDS:
        return EXTERNAL_KINDS[cfg.kind].sample(cfg, int(batch_size), split=split, generator=generator, device=device)
    dtype = DTYPES[cfg.dtype]
    if cfg.kind == "iid":
        ch = sample_iid_channels(
            batch_size,
            antennas=cfg.antennas,
            users=cfg.users,
            ris_elements=[cfg.ris_elements] * int(cfg.num_hops),
            generator=generator,
            device=draw_device(generator, device),
            dtype=dtype,
            noise_power=1.0,
            direct_link=bool(cfg.direct_link),
        ).to(device)
        ch.meta.update(scenario=cfg.name, kind="iid")
        ch.ris_hardware = hardware_from_scenario(cfg)  # the RIS elements the channels are served by
        return ch
    if cfg.kind == "network":  # R RISs as a graph (ris_thz.channel.network)
        from .network import sample_network_channels

        ch = sample_network_channels(cfg, int(batch_size), generator, device, dtype,
                                     kappa_per_m=absorption_coefficient(cfg), noise_power=scenario_noise_power_w(cfg),
                                     receiver_loss=receiver_loss)
        ch.ris_hardware = hardware_from_scenario(cfg)
        return ch
    if int(cfg.subcarriers) > 1:  # wideband OFDM: S subcarriers; S = 1 is the carrier alone (_sample_geometric)
        from .wideband import sample_wideband_channels

        ch = sample_wideband_channels(cfg, int(batch_size), generator=generator, device=device)
    else:
        ch = _sample_geometric(cfg, int(batch_size), generator, device)
    ch.ris_hardware = hardware_from_scenario(cfg)  # the RIS elements the channels are served by
    return ch


DISTANCE_GROUPS = 8  # distances drawn per call of sample_over_distances (each group shares one layout)


def sample_over_distances(cfg, batch_size: int, distance_range, *, generator: torch.Generator | None = None,
                          device=None, groups: int = DISTANCE_GROUPS) -> Channels:
    """``batch_size`` realisations of ``cfg`` whose BS -> user-cluster distance d is uniform in ``distance_range``
    = [lo, hi] m (training over the whole cell).

    The batch is split into min(B, ``groups``) consecutive groups; each group draws its own d ~ U[lo, hi] from
    ``generator`` and is sampled at that distance exactly as :func:`sample_channels` would (chain placement:
    the RISs move with d, as at an evaluation distance). One layout per group keeps the draw batched; over
    many batches the distances cover [lo, hi] uniformly. ``meta["distances_m"]`` holds the d of every
    realisation [B]."""
    cfg = as_scenario_config(cfg)
    lo, hi = (float(x) for x in distance_range)
    n = int(batch_size)
    count = max(1, min(n, int(groups)))
    sizes = [n // count + (1 if j < n % count else 0) for j in range(count)]
    rand_device = draw_device(generator, torch.device("cpu") if device is None else torch.device(device))
    d = lo + (hi - lo) * torch.rand(count, generator=generator, device=rand_device, dtype=torch.float64)
    parts = [sample_channels(dataclasses.replace(cfg, distance_m=float(dj)), size, generator=generator,
                             device=device) for dj, size in zip(d.tolist(), sizes)]
    out = concat_channels(parts)
    out.meta["distances_m"] = torch.repeat_interleave(d.cpu(), torch.tensor(sizes))
    return out


NARROWBAND_META = ("scenario", "kind", "wavelength_m", "kappa_per_m", "bs_position", "ris_centres", "user_centre",
                   "user_positions_m")


def _sample_geometric(cfg, batch_size: int, generator, device) -> Channels:
    """The geometric scenario at its carrier f_c: :func:`ris_thz.channel.wideband.sample_frequencies` at the one
    frequency f_c (the same links, fading, users, scatterers and blockage, bit for bit the narrowband model of
    eqs. sys_11 and modelthz1-5), with a narrowband ``meta``: ``kappa_per_m`` one number, no subcarrier keys."""
    from .wideband import sample_frequencies

    carrier = torch.tensor([float(cfg.frequency_hz)], dtype=torch.float64)
    ch = sample_frequencies(cfg, batch_size, carrier, generator=generator, device=device)
    ch.meta = {**{k: ch.meta[k] for k in NARROWBAND_META}, "kappa_per_m": ch.meta["kappa_per_m"][0]}
    return ch
