"""Seeded random streams. Every random draw in ris_thz goes through a ``torch.Generator`` made here."""

from __future__ import annotations

import torch


def make_generator(seed: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch.Generator on ``device`` seeded with ``seed`` (one per independent stream)."""
    gen = torch.Generator(device=torch.device(device))
    gen.manual_seed(int(seed))
    return gen


def complex_normal(
    shape,
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.complex64,
) -> torch.Tensor:
    """i.i.d. CN(0, 1) samples (real and imaginary parts N(0, 1/2)) of the given complex dtype."""
    real_dtype = torch.empty((), dtype=dtype).real.dtype
    if device is None and generator is not None:
        device = generator.device
    parts = torch.randn(*shape, 2, generator=generator, device=device, dtype=real_dtype)
    return torch.view_as_complex(parts * 0.5**0.5)
