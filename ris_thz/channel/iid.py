"""The normalised ``iid`` scenario of the single-hop DRL literature: every link CN(0, 1), unit path loss."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .container import Channels
from .random import complex_normal


def sample_iid_channels(
    batch_size: int,
    *,
    antennas: int,
    users: int,
    ris_elements: Sequence[int],
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.complex64,
    noise_power: float = 1.0,
    direct_link: bool = True,
) -> Channels:
    """Rayleigh channels with unit variance on every link (H_i, g_k and the direct w_k).

    With ``noise_power = 1`` the transmit power in W *is* the SNR P/sigma^2 (30 dB -> P_t = 1000).
    ``direct_link=False``: w = 0 exactly (no BS-user link, Huang et al. 2020). w is still drawn, last, so the
    H_i and g of a seeded call are those of ``direct_link=True`` and the generator ends in the same state.
    """
    for name, value in (("batch_size", batch_size), ("antennas", antennas), ("users", users)):
        if int(value) <= 0:
            raise ValueError(f"{name}: must be a positive integer, got {value}")
    if any(int(n) <= 0 for n in ris_elements):
        raise ValueError(f"ris_elements: every N_i must be >= 1, got {list(ris_elements)}")

    def draw(*shape):
        return complex_normal((batch_size, *shape), generator, device, dtype)

    H, prev = [], antennas
    for n in ris_elements:
        H.append(draw(n, prev))
        prev = n
    g = draw(users, prev) if ris_elements else None
    w = draw(users, antennas)
    if not direct_link:
        w = torch.zeros_like(w)
    return Channels(H=H, g=g, w=w, noise_power=noise_power, meta={"scenario": "iid"})
