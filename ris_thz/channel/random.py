"""Seeded random streams. Every random draw in ris_thz goes through a ``torch.Generator`` made here."""

from __future__ import annotations

import torch


def make_generator(seed: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch.Generator on ``device`` seeded with ``seed`` (one per independent stream)."""
    gen = torch.Generator(device=torch.device(device))
    gen.manual_seed(int(seed))
    return gen


def real_dtype(dtype: torch.dtype) -> torch.dtype:
    """The real dtype of a complex dtype (complex64 -> float32, complex128 -> float64); reals map to themselves."""
    return torch.empty((), dtype=dtype).real.dtype


def draw_device(generator: torch.Generator | None, device=None) -> torch.device | None:
    """Where random numbers are drawn: the generator's device (torch requires it), else ``device``."""
    return generator.device if generator is not None else device


def complex_normal(
    shape,
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.complex64,
) -> torch.Tensor:
    """i.i.d. CN(0, 1) samples (real and imaginary parts N(0, 1/2)) of the given complex dtype."""
    device = draw_device(generator) if device is None else device
    parts = torch.randn(*shape, 2, generator=generator, device=device, dtype=real_dtype(dtype))
    return torch.view_as_complex(parts * 0.5**0.5)
