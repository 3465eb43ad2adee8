"""Training checkpoints: one self-contained file (config + agent + counters), written atomically, loaded safely.

``<run dir>/checkpoint.pt`` is replaced in a single rename every ``budget.checkpoint_interval`` env steps and at
the end, so a killed run always leaves the previous complete checkpoint behind. The resolved config travels
inside the file: :func:`ris_thz.training.load_policy` needs nothing else.

Safety: a checkpoint holds plain data only -- dicts / lists / tuples of tensors, numbers, strings and None
(:func:`plain_state` converts numpy values and dataclasses at save time and refuses anything else) -- and is
read with ``torch.load(weights_only=True)``, which never imports or calls code named in the file. A shared
``checkpoint.pt`` whose pickle would run code is refused with a one-line error instead of being executed.
"""

from __future__ import annotations

import dataclasses
import errno
import pickle
import re
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch

from .rundir import atomic_path

CHECKPOINT_NAME = "checkpoint.pt"
FORMAT_VERSION = 1
_SCALARS = (bool, int, float, complex, str, bytes, type(None))
_TORCH_VALUES = (torch.Tensor, torch.Size, torch.dtype, torch.device)


def checkpoint_path(path: str | Path, *, key: str = "checkpoint") -> Path:
    """A checkpoint file, or the checkpoint inside a run dir; ValueError naming ``key`` when there is none."""
    path = Path(path)
    candidate = path / CHECKPOINT_NAME if path.is_dir() else path
    if not candidate.is_file():
        where = f"run dir {str(path)!r} has no {CHECKPOINT_NAME}" if path.is_dir() else f"no such file {str(path)!r}"
        raise ValueError(f"{key}: {where} (pass a training run dir or a .pt checkpoint)")
    return candidate


def plain_state(obj: Any, where: str = "checkpoint") -> Any:
    """``obj`` as data ``torch.load(weights_only=True)`` reads back: containers of tensors and scalars; numpy
    arrays / scalars become tensors / Python numbers, dataclasses dicts. TypeError naming the entry otherwise."""
    if isinstance(obj, _TORCH_VALUES) or isinstance(obj, _SCALARS):
        return obj
    if isinstance(obj, dict):
        items = ((k, plain_state(v, f"{where}.{k}")) for k, v in obj.items())
        return OrderedDict(items) if isinstance(obj, OrderedDict) else dict(items)
    if isinstance(obj, (list, tuple)):
        values = [plain_state(v, f"{where}[{i}]") for i, v in enumerate(obj)]
        return values if isinstance(obj, list) else tuple(values)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return plain_state({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}, where)
    module = type(obj).__module__
    if module == "numpy":
        import numpy as np

        if isinstance(obj, np.ndarray):
            return torch.from_numpy(np.ascontiguousarray(obj))
        if isinstance(obj, np.generic):
            return obj.item()
    if module.startswith("omegaconf"):
        from omegaconf import OmegaConf

        return plain_state(OmegaConf.to_container(obj, resolve=True), where)
    raise TypeError(f"{where}: a checkpoint holds plain data only (tensors, numbers, strings, containers), "
                    f"got {type(obj).__module__}.{type(obj).__qualname__}")


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    path = Path(path)
    data = plain_state({"format_version": FORMAT_VERSION, **state})
    with atomic_path(path) as tmp:
        try:
            torch.save(data, tmp)
        except RuntimeError as err:  # torch's zip writer: a short write (disk full, file size limit) -> OSError
            if not any(t in str(err) for t in ("inline_container", "unexpected pos", "PytorchStreamWriter",
                                                 "file write failed")):
                raise
            free = _free_space(path.parent)
            raise OSError(errno.ENOSPC, f"cannot write the checkpoint (disk full or file size limit{free}; the "
                                        "previous checkpoint is kept)", str(path)) from None
    return path


def _free_space(where: Path) -> str:
    import shutil

    try:
        return f": {shutil.disk_usage(where).free / 2**20:.0f} MiB free"
    except OSError:
        return ""


def _looks_like_torch_file(file: Path) -> bool:
    """A zip archive (torch.save's format) or a pickle (protocol 2+ starts with 0x80)."""
    import zipfile

    try:
        with open(file, "rb") as f:
            head = f.read(2)
        return zipfile.is_zipfile(file) or head[:1] == b"\x80"
    except OSError:
        return True


def _refusal(err: Exception) -> str:
    """What a weights_only load refused (``the global exec``, ``pickle operand 149``), from torch's message."""
    text = str(err)
    match = re.search(r"Unsupported global: GLOBAL ([\w.]+)", text)
    if match:
        return f"the global {match.group(1)}"
    _, sep, rest = text.partition("WeightsUnpickler error:")
    lines = [line.strip() for line in rest.splitlines() if line.strip()] if sep else []
    if lines:
        return lines[0].rstrip(".").replace("Unsupported operand", "the unsupported pickle operand")
    return type(err).__name__


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu", *,
                    key: str = "checkpoint") -> dict[str, Any]:
    """The state of a checkpoint (file or run dir), read with ``torch.load(weights_only=True)``: a file that is
    not plain data (a pickle that would import or call code) is refused; errors name ``key`` (``checkpoint``,
    ``resume``), one line."""
    file = checkpoint_path(path, key=key)
    try:
        with warnings.catch_warnings():  # a foreign pickle protocol: the refusal below says enough
            warnings.filterwarnings("ignore", message="Detected pickle protocol")
            state = torch.load(file, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:  # weights_only refused a global: code or a foreign object
        raise ValueError(f"{key}: refusing to load {str(file)!r}: not a plain-data checkpoint (its pickle holds "
                         f"{_refusal(err)}, which torch.load(weights_only=True) never runs); only load checkpoints "
                         "written by ris_thz.train") from None
    except Exception as err:  # noqa: BLE001  (a truncated, foreign or unreadable file)
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        if not _looks_like_torch_file(file):  # config.yaml, a CSV ...: torch's message would be a bare byte code
            first = f"not a torch checkpoint file (pass a training run dir or its {CHECKPOINT_NAME})"
        raise ValueError(f"{key}: cannot read {str(file)!r}: {first}") from None
    if not isinstance(state, dict) or state.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{key}: {str(file)!r} is not a ris_thz training checkpoint (format {FORMAT_VERSION})")
    return state
