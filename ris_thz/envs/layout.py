"""Complex <-> real feature layout shared by the action decoder and the observation transforms.

TorchRL specs cannot be complex, and the paper feeds "the real part and the imaginary part separately"
(Section IV.B.1-2). A complex tensor ``z`` [*batch, *shape] becomes ``2 * prod(shape)`` reals:

* ``blocks``: [Re(vec z), Im(vec z)] (the paper's two input ports);
* ``interleaved``: [Re z_1, Im z_1, Re z_2, Im z_2, ...] (``view_as_real`` flattened: no copy).

``vec`` is the row-major flattening of ``shape``. The functions take either the complex tensor or its real
view ``[..., 2]`` (what the environment puts in its tensordict).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

Tensor = torch.Tensor


def real_view_to_features(view: Tensor, ndim: int, layout: str) -> Tensor:
    """[*batch, *shape, 2] real view -> [*batch, 2 * prod(shape)] features (``ndim`` = len(shape))."""
    batch = view.shape[: view.ndim - ndim - 1]
    if layout == "interleaved":
        return view.reshape(*batch, -1)
    if layout == "blocks":
        flat = view.reshape(*batch, -1, 2)
        return flat.transpose(-1, -2).reshape(*batch, -1)
    raise ValueError(f"env.layout: expected 'blocks' or 'interleaved', got {layout!r}")


def features_to_real_view(features: Tensor, shape: Sequence[int], layout: str) -> Tensor:
    """Inverse of :func:`real_view_to_features`: [*batch, 2 * prod(shape)] -> [*batch, *shape, 2]."""
    batch = features.shape[:-1]
    n = math.prod(shape)
    if features.shape[-1] != 2 * n:
        raise ValueError(f"expected {2 * n} features for a complex tensor of shape {list(shape)}, got {features.shape[-1]}")
    if layout == "interleaved":
        return features.reshape(*batch, *shape, 2)
    if layout == "blocks":
        return features.reshape(*batch, 2, n).transpose(-1, -2).reshape(*batch, *shape, 2)
    raise ValueError(f"env.layout: expected 'blocks' or 'interleaved', got {layout!r}")


def features_to_complex(features: Tensor, shape: Sequence[int], layout: str) -> Tensor:
    """[*batch, 2 * prod(shape)] reals -> complex [*batch, *shape] (a view when possible)."""
    view = features_to_real_view(features, shape, layout)
    if view.stride(-1) != 1 or any(s % 2 for s in view.stride()[:-1]) or view.storage_offset() % 2:
        view = view.contiguous()
    return torch.view_as_complex(view)


def complex_to_features(z: Tensor, ndim: int, layout: str) -> Tensor:
    """complex [*batch, *shape] -> real [*batch, 2 * prod(shape)] (``ndim`` = len(shape))."""
    return real_view_to_features(torch.view_as_real(z.resolve_conj()), ndim, layout)
