"""Training checkpoints: one self-contained file (config + agent + counters), written atomically.

``<run dir>/checkpoint.pt`` is replaced in a single rename every ``budget.checkpoint_interval`` env steps and at
the end, so a killed run always leaves the previous complete checkpoint behind. The resolved config travels
inside the file: :func:`ris_thz.training.load_policy` needs nothing else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from .rundir import atomic_path

CHECKPOINT_NAME = "checkpoint.pt"
FORMAT_VERSION = 1


def checkpoint_path(path: str | Path) -> Path:
    """A checkpoint file, or the checkpoint inside a run dir; ValueError when there is none."""
    path = Path(path)
    candidate = path / CHECKPOINT_NAME if path.is_dir() else path
    if not candidate.is_file():
        where = f"run dir {str(path)!r} has no {CHECKPOINT_NAME}" if path.is_dir() else f"no such file {str(path)!r}"
        raise ValueError(f"checkpoint: {where} (pass a training run dir or a .pt checkpoint)")
    return candidate


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save({"format_version": FORMAT_VERSION, **state}, tmp)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    file = checkpoint_path(path)
    try:
        state = torch.load(file, map_location=map_location, weights_only=False)
    except Exception as err:  # a truncated or foreign file
        raise ValueError(f"checkpoint: cannot read {str(file)!r}: {err}") from None
    if not isinstance(state, dict) or state.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"checkpoint: {str(file)!r} is not a ris_thz training checkpoint (format {FORMAT_VERSION})")
    return state
