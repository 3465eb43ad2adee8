"""Scenarios whose channels come from a channel-set file (:mod:`ris_thz.channel.io`) instead of the sampler:

* ``kind=file``: the file ``scenario.path`` (written by ``python -m ris_thz.channel.export``, by a ray tracer,
  from measurements or by another simulator);
* ``kind=raytraced``: a Sionna RT trace of the scenario layout in a scene (``scenario.raytrace``,
  :mod:`ris_thz.channel.raytrace`), traced once and cached as a channel-set file (``scenario.path``, default
  ``runs/.cache/raytrace/<config hash>.npz``) so that a figure or a training run never traces twice.

Both serve the file's realisations through one train / held-out split (``scenario.channel_set``,
:func:`ris_thz.channel.io.select_channels`): the held-out set is the first realisations in file order, training
draws pick from the rest with the run's seeded stream. The sizes (``hop``, ``users``, ``antennas``,
``ris_elements``) must equal the file's; P_t (``tx_power_w``) and the RIS hardware (``phase_bits``, ...) come
from the config, the noise power from the file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import torch

from .io import ChannelSet, cached_channel_set, select_channels
from .scenario import DTYPES, EXTERNAL_KINDS, ExternalKind, check_unread_fields, validate_scenario

SOURCE_KINDS = ("file", "raytraced")
RIS_HARDWARE_FIELDS = {"phase_bits", "ris_amplitude", "ris_beta_min", "ris_phi_rad", "ris_alpha"}
# what kind=file reads; every other scenario field must keep its default (it would have no effect)
FILE_FIELDS = {"name", "kind", "path", "channel_set", "num_hops", "users", "antennas", "ris_elements",
               "tx_power_w", "bandwidth_hz", "dtype"} | RIS_HARDWARE_FIELDS
# what kind=raytraced reads: the layout of the geometric scenario, the carrier, the noise and the atmosphere
RAYTRACE_GEOMETRY_FIELDS = {"ris_rows", "frequency_hz", "noise_psd_dbm_hz", "noise_figure_db", "distance_m",
                            "element_spacing_wl", "bs_spacing_wavelengths", "placement", "disk_diameter_m",
                            "layout_seed", "ris_offset_m", "ends_offset_m", "ris_facing", "ris_tilt_deg",
                            "user_spread_m", "user_layout", "cell_min_m", "cell_max_m", "absorption",
                            "element_model", "cos_q_exponent"}
RAYTRACE_FIELDS = FILE_FIELDS | RAYTRACE_GEOMETRY_FIELDS | {"raytrace"}
# the fields a trace depends on (its cache key): not P_t, the hardware, the split or the name
TRACE_KEY_FIELDS = sorted(RAYTRACE_FIELDS - RIS_HARDWARE_FIELDS - {"name", "path", "channel_set", "tx_power_w"})
RAYTRACE_CACHE_DIR = Path("runs") / ".cache" / "raytrace"
MATERIALS = ("itu", "itu_clamped")


def _check(name: str, ok: bool, requirement: str, value) -> None:
    if not ok:
        raise ValueError(f"{name}: must be {requirement}, got {value!r}")


def validate_source_scenario(cfg) -> None:
    """ValueError naming the first invalid field of a ``file`` / ``raytraced`` scenario (a ScenarioConfig)."""
    fraction = cfg.channel_set.heldout_fraction
    _check("channel_set.heldout_fraction", isinstance(fraction, (int, float)) and 0 <= fraction <= 1,
           "in [0, 1] (the share of the file's realisations held out for evaluation)", fraction)
    if cfg.kind == "file":
        check_unread_fields(cfg, FILE_FIELDS, "a channel-set file holds its own channels (only the sizes, "
                            "tx_power_w, bandwidth_hz, dtype and the RIS hardware act)")
        _check("path", bool(cfg.path), "a channel-set file for kind=file (scenario.path=<file.npz>)", cfg.path)
        check_file_sizes(cfg, cached_channel_set(cfg.path))
        return
    check_unread_fields(cfg, RAYTRACE_FIELDS, "kind=raytraced traces the scenario layout in a scene")
    _validate_raytrace(cfg)


def _validate_raytrace(cfg) -> None:
    rt = cfg.raytrace
    # the layout fields as a geometric scenario checks them
    validate_scenario(dataclasses.replace(cfg, kind="geometric", path=None,
                                          channel_set=type(cfg.channel_set)(), raytrace=type(rt)()))
    _check("raytrace.scene", isinstance(rt.scene, str) and bool(rt.scene), "a built-in scene name or a scene file",
           rt.scene)
    _check("raytrace.origin_m", len(rt.origin_m) == 3 and all(math.isfinite(float(x)) for x in rt.origin_m),
           "[x, y, z] finite (m)", rt.origin_m)
    if rt.user_positions_m is not None:
        rows = [list(p) for p in rt.user_positions_m]
        _check("raytrace.user_positions_m", bool(rows) and all(len(p) == 3 and all(math.isfinite(float(x)) for x in p)
                                                                for p in rows),
               "a non-empty list of [x, y, z] finite positions (m)", rt.user_positions_m)
        _check("raytrace.user_positions_m", len(rows) % int(cfg.users) == 0,
               f"a multiple of users = {cfg.users} positions (realisation b serves rows b K .. b K + K - 1)", len(rows))
    if rt.ris_centres_m is not None:
        rows = [list(p) for p in rt.ris_centres_m]
        _check("raytrace.ris_centres_m", len(rows) == int(cfg.num_hops) and all(
            len(p) == 3 and all(math.isfinite(float(x)) for x in p) for p in rows),
            f"num_hops = {cfg.num_hops} finite [x, y, z] RIS centres (m, layout coordinates)", rt.ris_centres_m)
    _check("raytrace.drops", int(rt.drops) >= 1, "an integer >= 1", rt.drops)
    _check("raytrace.max_depth", int(rt.max_depth) >= 0, "an integer >= 0", rt.max_depth)
    _check("raytrace.samples_per_src", int(rt.samples_per_src) >= 1, "an integer >= 1", rt.samples_per_src)
    _check("raytrace.materials", rt.materials in MATERIALS, f"one of {', '.join(MATERIALS)}", rt.materials)


def check_file_sizes(cfg, channel_set: ChannelSet) -> None:
    """The config's sizes and bandwidth must be the file's (the env, the learners and the pre-flight read them)."""
    sizes = channel_set.header["sizes"]
    ris = sizes["ris_elements"]
    where = channel_set.channels.meta["channel_set"]
    have = f"hop={len(ris)} users={sizes['users']} antennas={sizes['antennas']}" + (
        f" ris_elements={ris[0]}" if ris else "")
    for name, value, want in (("num_hops", cfg.num_hops, len(ris)), ("users", cfg.users, sizes["users"]),
                              ("antennas", cfg.antennas, sizes["antennas"])):
        if int(value) != int(want):
            raise ValueError(f"{name}: the channel-set file {where} holds {name}={want}, the config says {value}; "
                             f"pass {have}")
    if ris and any(n != ris[0] for n in ris):
        raise ValueError(f"ris_elements: the channel-set file {where} has RISs of {ris} elements; the apps need one "
                         "N_i for every RIS")
    if ris and int(cfg.ris_elements) != ris[0]:
        raise ValueError(f"ris_elements: the channel-set file {where} holds ris_elements={ris[0]}, the config says "
                         f"{cfg.ris_elements}; pass {have}")
    bandwidth = float(channel_set.header["bandwidth_hz"])
    if not math.isclose(float(cfg.bandwidth_hz), bandwidth, rel_tol=1e-12):
        raise ValueError(f"bandwidth_hz: the channel-set file {where} holds channels (and noise powers) for "
                         f"{bandwidth:g} Hz, the config says {cfg.bandwidth_hz:g}; pass "
                         f"scenario.bandwidth_hz={bandwidth:g}")


def trace_key(cfg) -> str:
    """The cache key of a ray trace: a hash of every field the traced channels depend on."""
    values = {name: getattr(cfg, name) for name in TRACE_KEY_FIELDS}
    values = {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in values.items()}
    text = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def raytrace_path(cfg) -> Path:
    """Where a ``raytraced`` scenario's channel-set file lives: ``scenario.path`` or the cache dir by key."""
    return Path(cfg.path) if cfg.path else RAYTRACE_CACHE_DIR / f"{trace_key(cfg)}.npz"


def raytraced_channel_set(cfg) -> ChannelSet:
    """The traced channel set of ``cfg``: read from its cache file when that holds this configuration's trace
    (same key), else traced (needs the ``raytrace`` extra) and written there first."""
    path, key = raytrace_path(cfg), trace_key(cfg)
    if path.is_file():
        cached = cached_channel_set(path)
        held = cached.header.get("provenance", {}).get("trace_key")
        if held == key:
            return cached
        raise ValueError(f"path: {path} holds the trace of another configuration (key {held}, this one {key}); "
                         "remove it or give another scenario.path")
    from .raytrace.trace import trace_scenario

    trace_scenario(cfg, path, key)
    return cached_channel_set(path)


def sample_source_channels(cfg, batch_size: int, *, split: str = "train", generator: torch.Generator | None = None,
                           device=None):
    """``batch_size`` realisations of a ``file`` / ``raytraced`` scenario's ``split`` (:func:`select_channels`)."""
    from .ris_hardware import hardware_from_scenario

    channel_set = cached_channel_set(cfg.path) if cfg.kind == "file" else raytraced_channel_set(cfg)
    check_file_sizes(cfg, channel_set)
    out = select_channels(channel_set, batch_size, split=split, heldout_fraction=cfg.channel_set.heldout_fraction,
                          generator=generator, device=device)
    if out.dtype != DTYPES[cfg.dtype]:
        out = out.to(out.device, dtype=DTYPES[cfg.dtype])
    out.meta.update(scenario=cfg.name, kind=cfg.kind)
    out.ris_hardware = hardware_from_scenario(cfg)
    return out


for _kind in SOURCE_KINDS:
    EXTERNAL_KINDS[_kind] = ExternalKind(validate_source_scenario, sample_source_channels)
