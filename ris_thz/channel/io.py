"""Channel-set files: one documented layout for channels from any source (this simulator, a ray tracer, a
measurement, another simulator), read by every app through ``scenario=file scenario.path=<file>``.

Layout (``format = "ris_thz.channel_set"``, ``version = 1``): a NumPy ``.npz`` archive -- a zip of ``.npy``
arrays, written uncompressed, read with ``allow_pickle=False`` (no code runs on load). Arrays (B realisations,
K users, M BS antennas, I RIS hops, N_i elements of RIS i, N_0 = M; complex arrays all of one dtype,
``complex64`` or ``complex128``):

=====================  ==========================  ===========================================================
array                  shape                       what it holds
=====================  ==========================  ===========================================================
``header``             uint8 [L]                   UTF-8 JSON (below)
``H_1`` .. ``H_I``     complex [B or 1, N_i, N_i-1]  BS -> RIS 1, RIS i-1 -> RIS i (eq. sys_1); a leading 1 is
                                                   one matrix shared by every realisation (fixed infrastructure)
``g``                  complex [B, K, N_I]         last RIS -> users, row k is g_k^T (absent for I = 0)
``w``                  complex [B, K, M]           direct BS -> users, row k is w_k
``noise_power_w``      float64 [B]                 sigma_n^2 per realisation, W
``subcarrier_hz``      float64 [S]                 the frequencies the channels hold (S = 1: the carrier), Hz
``bs_positions_m``     float64 [M, 3]              optional: BS antenna positions, m
``ris_positions_m_i``  float64 [N_i, 3]            optional: element positions of RIS i (i = 1 .. I), m
``ris_normals``        float64 [I, 3]              optional: unit normals of the RISs (front side)
``user_positions_m``   float64 [B, K, 3]           optional: user positions, m
=====================  ==========================  ===========================================================

The channels are complex baseband amplitude gains (linear field ratios: |h|^2 is the power gain of the link,
path loss included), the convention of :class:`ris_thz.channel.Channels`; element index n of RIS i is row
n of ``H_i`` and column n of ``H_{i+1}`` / ``g``. The header JSON::

    {"format": "ris_thz.channel_set", "version": 1,
     "sizes": {"realisations": B, "users": K, "antennas": M, "ris_elements": [N_1, ..., N_I]},
     "dtype": "complex64", "carrier_hz": f_c, "bandwidth_hz": W,
     "units": {<array or key>: <unit>, ...}   (exactly :data:`UNITS`),
     "provenance": {"source": ..., "created_utc": ..., "ris_thz": <version>, ...}}

``provenance`` is free-form (the writer's scenario, tool versions, material assumptions of a ray trace, ...);
everything else is checked on load (:func:`load_channel_set`): shapes, dtypes, finite values, positive noise
powers and frequencies, and the units; each failure is one line naming the file and the field.

Why ``.npz``: numpy is already a dependency (no new package), complex64 / complex128 are native dtypes (bit
identical round trips), and the format is a plain zip of ``.npy`` files (numpy's documented NEP 1 layout) that
other languages read with a zip and a 10-line header parser. HDF5 (h5py) would add a compiled dependency;
safetensors has no complex dtype (real / imaginary pairs and a convention for them).
"""

from __future__ import annotations

import datetime
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .container import Channels

FORMAT = "ris_thz.channel_set"
VERSION = 1
UNITS = {
    "H_i, g, w": "complex amplitude gain (linear field ratio; |h|^2 = power gain)",
    "noise_power_w": "W",
    "subcarrier_hz": "Hz",
    "carrier_hz": "Hz",
    "bandwidth_hz": "Hz",
    "positions": "m",
}
COMPLEX_DTYPES = {"complex64": np.complex64, "complex128": np.complex128}
SPLITS = ("train", "heldout")


@dataclass
class ChannelSetConfig:
    """The train / held-out split of a channel-set file's realisations (``scenario.channel_set``; kinds ``file``
    and ``raytraced``): the first round(heldout_fraction B) realisations of the file are the held-out split
    (the evaluation set of evaluate, a training run and the figures, taken in file order), the rest the
    training split (each training draw picks realisations uniformly from it with the run's seeded stream)."""

    heldout_fraction: float = 0.25  # share of the file's realisations held out for evaluation, in [0, 1] (1 = all: evaluate only; 0 = none: training only)


@dataclass
class ChannelSet:
    """A loaded channel-set file: the channels, the header (sizes, units, provenance) and the optional positions."""

    channels: Channels
    header: dict
    positions: dict = field(default_factory=dict)

    @property
    def carrier_hz(self) -> float:
        return float(self.header["carrier_hz"])


class ChannelSetError(ValueError):
    """A channel-set file that does not follow the layout (the message names the file and the field)."""


def _fail(path, field_name: str, text: str):
    raise ChannelSetError(f"{field_name}: channel-set file {path}: {text}")


def _ris_elements(channels: Channels) -> list[int]:
    return [int(n) for n in channels.ris_elements]


def save_channel_set(path: str | Path, channels: Channels, *, carrier_hz: float, bandwidth_hz: float,
                     provenance: dict | None = None, subcarrier_hz=None, positions: dict | None = None,
                     shared_hops: bool = False) -> Path:
    """Write ``channels`` to ``path`` in the layout of this module (atomically: a crash leaves no half file).

    Args:
        channels: the realisations (any device; written from CPU copies).
        carrier_hz, bandwidth_hz: f_c and the band the noise power was computed for, Hz.
        provenance: free-form JSON-serialisable dict (the writer adds ``created_utc`` and ``ris_thz``).
        subcarrier_hz: the S frequencies the channels hold (default [carrier_hz]).
        positions: optional arrays by name (``bs_positions_m``, ``ris_positions_m_<i>``, ``ris_normals``,
            ``user_positions_m``), float, m.
        shared_hops: store each H_i once ([1, N_i, N_i-1]) -- every realisation must hold the same H_i.
    """
    from .. import __version__
    from ..rundir import atomic_path

    path = Path(path)
    B = channels.batch_size
    dtype = str(channels.dtype).replace("torch.", "")
    if dtype not in COMPLEX_DTYPES:
        raise ChannelSetError(f"dtype: channels of dtype {dtype} cannot be written (complex64 | complex128)")
    arrays: dict[str, np.ndarray] = {}
    for i, H_i in enumerate(channels.H, start=1):
        H_i = H_i.detach().cpu()
        if shared_hops:
            if not bool((H_i == H_i[:1]).all()):
                raise ChannelSetError(f"H_{i}: shared_hops=True needs the same H_{i} in every realisation")
            H_i = H_i[:1]
        arrays[f"H_{i}"] = H_i.numpy()
    if channels.num_hops:
        arrays["g"] = channels.g.detach().cpu().numpy()
    arrays["w"] = channels.w.detach().cpu().numpy()
    arrays["noise_power_w"] = channels.noise_tensor().detach().cpu().to(torch.float64).numpy()
    freqs = [float(carrier_hz)] if subcarrier_hz is None else [float(f) for f in subcarrier_hz]
    arrays["subcarrier_hz"] = np.asarray(freqs, dtype=np.float64)
    for name, value in (positions or {}).items():
        if name not in _optional_shapes(channels.num_hops):
            raise ChannelSetError(f"{name}: not a position array of the layout; known: "
                                  f"{', '.join(_optional_shapes(channels.num_hops))}")
        arrays[name] = np.asarray(torch.as_tensor(value).detach().cpu().to(torch.float64).numpy())
    prov = dict(provenance or {})
    prov.setdefault("created_utc", datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"))
    prov.setdefault("ris_thz", __version__)
    header = {
        "format": FORMAT, "version": VERSION,
        "sizes": {"realisations": B, "users": channels.num_users, "antennas": channels.num_antennas,
                  "ris_elements": _ris_elements(channels)},
        "dtype": dtype, "carrier_hz": float(carrier_hz), "bandwidth_hz": float(bandwidth_hz),
        "units": dict(UNITS), "provenance": prov,
    }
    arrays["header"] = np.frombuffer(json.dumps(header, default=str).encode("utf-8"), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:  # a file object: np.savez would append ".npz" to a temporary name
            np.savez(handle, **arrays)
    # the layout must read back (a writer bug is caught here, not by the next app)
    load_channel_set(path)
    return path


def _optional_shapes(num_hops: int) -> tuple[str, ...]:
    return ("bs_positions_m", *(f"ris_positions_m_{i}" for i in range(1, num_hops + 1)), "ris_normals",
            "user_positions_m")


def read_header(path: str | Path) -> dict:
    """The header of a channel-set file (format, version, sizes, units checked), without reading the channels."""
    path = Path(path)
    if not path.is_file():
        _fail(path, "path", "no such file")
    try:
        data = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as err:
        _fail(path, "path", f"not a .npz archive ({type(err).__name__}: {err})")
    if not isinstance(data, np.lib.npyio.NpzFile):
        _fail(path, "path", "not a .npz archive (a single .npy array)")
    with data:
        if "header" not in data.files:
            _fail(path, "header", "missing (not a channel-set file: see ris_thz.channel.io)")
        raw = data["header"]
    if raw.dtype != np.uint8 or raw.ndim != 1:
        _fail(path, "header", f"expected uint8 [L] (UTF-8 JSON), got {raw.dtype} {list(raw.shape)}")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        _fail(path, "header", f"not UTF-8 JSON ({err})")
    if not isinstance(header, dict):
        _fail(path, "header", "expected a JSON object")
    _check_header(path, header)
    return header


def _check_header(path, header: dict) -> None:
    if header.get("format") != FORMAT:
        _fail(path, "header.format", f"expected {FORMAT!r}, got {header.get('format')!r}")
    if header.get("version") != VERSION:
        _fail(path, "header.version", f"this reader knows version {VERSION}, got {header.get('version')!r}")
    sizes = header.get("sizes")
    if not isinstance(sizes, dict):
        _fail(path, "header.sizes", "missing")
    for key in ("realisations", "users", "antennas"):
        value = sizes.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            _fail(path, f"header.sizes.{key}", f"expected an integer >= 1, got {value!r}")
    ris = sizes.get("ris_elements")
    if not isinstance(ris, list) or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in ris):
        _fail(path, "header.sizes.ris_elements", f"expected a list of integers >= 1 (one per hop), got {ris!r}")
    if header.get("dtype") not in COMPLEX_DTYPES:
        _fail(path, "header.dtype", f"expected one of {', '.join(COMPLEX_DTYPES)}, got {header.get('dtype')!r}")
    for key in ("carrier_hz", "bandwidth_hz"):
        value = header.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            _fail(path, f"header.{key}", f"expected a finite number > 0 (Hz), got {value!r}")
    units = header.get("units")
    if not isinstance(units, dict):
        _fail(path, "header.units", "missing")
    for key, unit in UNITS.items():
        if units.get(key) != unit:
            _fail(path, f"header.units.{key}", f"expected {unit!r}, got {units.get(key)!r}")
    extra = sorted(set(units) - set(UNITS))
    if extra:
        _fail(path, f"header.units.{extra[0]}", f"not a field of the layout (known: {', '.join(UNITS)})")
    if not isinstance(header.get("provenance", {}), dict):
        _fail(path, "header.provenance", "expected a JSON object")


def _array(path, data, name: str, shape: tuple, kind: str, dtype: str | None = None) -> np.ndarray:
    """Array ``name`` with ``shape`` (None: any size on that axis), of ``kind`` complex | float, finite."""
    if name not in data.files:
        _fail(path, name, "missing")
    arr = data[name]
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"
        _fail(path, name, f"expected shape {want}, got {list(arr.shape)}")
    if kind == "complex" and arr.dtype != COMPLEX_DTYPES[dtype]:
        _fail(path, name, f"expected dtype {dtype} (header.dtype), got {arr.dtype}")
    if kind == "float" and arr.dtype not in (np.float32, np.float64):
        _fail(path, name, f"expected a float dtype (float64), got {arr.dtype}")
    if not np.isfinite(arr).all():
        _fail(path, name, f"{int((~np.isfinite(arr)).sum())} non-finite value(s) (NaN / inf)")
    return arr


def load_channel_set(path: str | Path, device=None) -> ChannelSet:
    """Read and check a channel-set file: :class:`ChannelSet` with the channels on ``device`` (default CPU).

    Every check failure is a :class:`ChannelSetError` (a ValueError) naming the field: a missing array, a shape
    that disagrees with ``header.sizes``, a dtype other than ``header.dtype``, NaN / inf, a noise power or
    frequency <= 0, units other than :data:`UNITS`."""
    path = Path(path)
    header = read_header(path)
    sizes, dtype = header["sizes"], header["dtype"]
    B, K, M, ris = sizes["realisations"], sizes["users"], sizes["antennas"], sizes["ris_elements"]
    I = len(ris)
    with np.load(path, allow_pickle=False) as data:
        known = {"header", *(f"H_{i}" for i in range(1, I + 1)), "w", "noise_power_w", "subcarrier_hz",
                 *_optional_shapes(I), *(["g"] if I else [])}
        extra = sorted(set(data.files) - known)
        if extra:
            _fail(path, extra[0], f"not an array of the layout for I = {I} hops (header.sizes.ris_elements)")
        H = []
        prev = M
        for i, n in enumerate(ris, start=1):
            arr = _array(path, data, f"H_{i}", (None, n, prev), "complex", dtype)
            if arr.shape[0] not in (1, B):
                _fail(path, f"H_{i}", f"expected leading size 1 (shared) or B = {B}, got {arr.shape[0]}")
            H.append(torch.from_numpy(arr).expand(B, n, prev))
            prev = n
        g = torch.from_numpy(_array(path, data, "g", (B, K, prev), "complex", dtype)) if I else None
        w = torch.from_numpy(_array(path, data, "w", (B, K, M), "complex", dtype))
        noise = _array(path, data, "noise_power_w", (B,), "float")
        if not (noise > 0).all():
            _fail(path, "noise_power_w", f"must be > 0 (W), got min {float(noise.min())!r}")
        freqs = _array(path, data, "subcarrier_hz", (None,), "float")
        if freqs.size == 0 or not (freqs > 0).all():
            _fail(path, "subcarrier_hz", "expected at least one frequency, every one > 0 (Hz)")
        shapes = {"bs_positions_m": (M, 3), "ris_normals": (I, 3), "user_positions_m": (B, K, 3),
                  **{f"ris_positions_m_{i}": (n, 3) for i, n in enumerate(ris, start=1)}}
        positions = {name: torch.from_numpy(_array(path, data, name, shape, "float"))
                     for name, shape in shapes.items() if name in data.files}
        positions["subcarrier_hz"] = torch.from_numpy(freqs)
    meta = {"channel_set": str(path), "carrier_hz": float(header["carrier_hz"]),
            "provenance": header.get("provenance", {})}
    channels = Channels(H=H, g=g, w=w, noise_power=torch.from_numpy(noise).to(torch.float64), meta=meta)
    if device is not None:
        channels = channels.to(device)
    return ChannelSet(channels=channels, header=header, positions=positions)


def split_indices(total: int, heldout_fraction: float) -> dict[str, torch.Tensor]:
    """{"heldout": the first round(f total) realisation indices, "train": the rest} (int64 tensors)."""
    held = int(round(float(heldout_fraction) * int(total)))
    index = torch.arange(int(total))
    return {"heldout": index[:held], "train": index[held:]}


_CACHE: dict[tuple, ChannelSet] = {}


def cached_channel_set(path: str | Path) -> ChannelSet:
    """:func:`load_channel_set` once per file version (path, size, mtime): a training run draws from memory."""
    path = Path(path).resolve()
    stat = path.stat() if path.is_file() else None
    key = (str(path), stat.st_size if stat else None, stat.st_mtime_ns if stat else None)
    if key not in _CACHE:
        _CACHE.clear()  # one file at a time
        _CACHE[key] = load_channel_set(path)
    return _CACHE[key]


def select_channels(channel_set: ChannelSet, batch_size: int, *, split: str, heldout_fraction: float,
                    generator: torch.Generator | None = None, device=None) -> Channels:
    """``batch_size`` realisations of the file's ``split``: held-out -- the first ``batch_size`` of the held-out
    split, in file order (the same set for every scheme and run); train -- drawn uniformly (with replacement)
    from the training split with ``generator``. A split too small is a one-line error naming the key."""
    if split not in SPLITS:
        raise ValueError(f"split: unknown {split!r}; allowed: {', '.join(SPLITS)}")
    total = channel_set.channels.batch_size
    index = split_indices(total, heldout_fraction)[split]
    n = int(batch_size)
    where = channel_set.channels.meta["channel_set"]
    if split == "heldout":
        if n > len(index):
            raise ValueError(f"num_channels: {n} held-out channels asked, the held-out split of {where} holds "
                             f"{len(index)} (scenario.channel_set.heldout_fraction={heldout_fraction:g} of {total} "
                             "realisations); ask for fewer (num_channels / budget.eval_channels) or raise the fraction")
        chosen = index[:n]
    else:
        if len(index) == 0:
            raise ValueError(f"channel_set.heldout_fraction: {heldout_fraction:g} leaves no training realisations "
                             f"in {where} ({total} in all); lower it to train from the file")
        from .random import draw_device

        draw = torch.randint(len(index), (n,), generator=generator, device=draw_device(generator, torch.device("cpu")))
        chosen = index[draw.cpu()]
    out = channel_set.channels[chosen]
    out.meta = dict(out.meta, split=split, indices=chosen)
    return out if device is None else out.to(device)
