"""The channel container every solver, the environment and the evaluation app take."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch

from .ris_hardware import IDEAL, RISHardware

Tensor = torch.Tensor


class ChannelSizes:
    """M, K, I, N_i and B read off ``self.w`` [B, K, M] and ``self.H`` (shared by every channel holder)."""

    H: list[Tensor]
    w: Tensor

    @property
    def batch_size(self) -> int:
        return self.w.shape[0]

    @property
    def num_users(self) -> int:
        return self.w.shape[1]

    @property
    def num_antennas(self) -> int:
        return self.w.shape[2]

    @property
    def num_hops(self) -> int:
        return len(self.H)

    @property
    def ris_elements(self) -> list[int]:
        return [H_i.shape[1] for H_i in self.H]


@dataclass
class Channels(ChannelSizes):
    """One batch of channel realisations of the multi-hop RIS system (eq. sys_1).

    Build it from the simulator (:func:`ris_thz.channel.sample_channels`) or from your own tensors
    (measurements, another simulator)::

        Channels(H=[H1, H2], g=g, w=w, noise_power=1e-10)

    Attributes:
        H: I complex tensors; ``H[0]`` [B, N_1, M] (BS -> RIS 1), ``H[i]`` [B, N_{i+1}, N_i].
        g: [B, K, N_I] complex, last RIS -> users (row k is g_k^T). For I = 0 pass [B, K, 0] or None.
        w: [B, K, M] complex, direct BS -> users (row k is w_k).
        noise_power: sigma_n^2 in W, a float or a [B] tensor.
        ris_hardware: the RIS elements' phase resolution and amplitude model (:class:`RISHardware`, default the
            ideal continuous unit-modulus element of the paper); every consumer (``solve``, the env, the
            evaluation) realises phases through :func:`ris_thz.system.feasible_phases` with it.
        network: ``scenario.kind=network``: the RIS graph's links (:class:`~.network.NetworkLinks`; then ``H = []``
            and the composite channel is :func:`ris_thz.system.network_channel`), else None (a chain).
    """

    H: list[Tensor]
    g: Tensor | None
    w: Tensor
    noise_power: Tensor | float = 1.0
    meta: dict = field(default_factory=dict)
    ris_hardware: RISHardware = IDEAL
    network: object = None

    def __post_init__(self) -> None:
        self.H = list(self.H)
        if self.ris_hardware is None:
            self.ris_hardware = IDEAL
        if not isinstance(self.ris_hardware, RISHardware):
            raise ValueError(f"ris_hardware: expected a RISHardware, got {type(self.ris_hardware).__name__}")
        if self.w.ndim != 3:
            raise ValueError(f"w: expected shape [B, K, M], got {tuple(self.w.shape)}")
        B, K, M = self.w.shape
        if self.g is None:
            if self.H:
                raise ValueError("g: required when there is at least one RIS hop (len(H) > 0)")
            self.g = self.w.new_zeros(B, K, 0)
        prev = M
        for i, H_i in enumerate(self.H):
            if H_i.ndim != 3 or H_i.shape[0] != B or H_i.shape[2] != prev:
                raise ValueError(
                    f"H[{i}]: expected shape [B={B}, N_{i + 1}, {prev}], got {tuple(H_i.shape)}"
                )
            prev = H_i.shape[1]
        expected_g = (B, K, prev if self.H else 0)
        if tuple(self.g.shape) != expected_g:
            raise ValueError(f"g: expected shape {list(expected_g)}, got {list(self.g.shape)}")
        noise = torch.as_tensor(self.noise_power)
        if noise.ndim > 1 or (noise.ndim == 1 and noise.shape[0] != B):
            raise ValueError(f"noise_power: expected a scalar or shape [{B}], got {tuple(noise.shape)}")
        if not bool((noise > 0).all()):
            raise ValueError("noise_power: must be > 0 (W)")
        if self.network is not None and (self.H or self.network.user_positions.shape[:2] != (B, K)):
            raise ValueError("network: expected H = [] and links of B realisations and K users")

    @property
    def device(self) -> torch.device:
        return self.w.device

    @property
    def dtype(self) -> torch.dtype:
        return self.w.dtype

    def noise_tensor(self) -> Tensor:
        """sigma_n^2 as a real [B] tensor on the channels' device."""
        noise = torch.as_tensor(self.noise_power, dtype=self.w.real.dtype, device=self.device)
        return noise.expand(self.batch_size) if noise.ndim == 0 else noise

    # ---- conversions -------------------------------------------------------------------------------
    def to(self, device=None, dtype: torch.dtype | None = None) -> "Channels":
        def cv(t: Tensor) -> Tensor:
            return t.to(device=device, dtype=dtype) if dtype is not None else t.to(device)

        noise = self.noise_power
        if isinstance(noise, Tensor):
            noise = noise.to(device)
        network = None if self.network is None else self.network.to(device, dtype)
        return Channels([cv(h) for h in self.H], cv(self.g), cv(self.w), noise, dict(self.meta), self.ris_hardware,
                        network)

    def __getitem__(self, index) -> "Channels":
        """Select realisations along the batch dimension (an int keeps a batch of one)."""
        if isinstance(index, int):
            index = slice(index, index + 1 if index != -1 else None)
        noise = self.noise_power
        if isinstance(noise, Tensor) and noise.ndim == 1:
            noise = noise[index]
        return Channels([h[index] for h in self.H], self.g[index], self.w[index], noise, dict(self.meta),
                        self.ris_hardware,
                        None if self.network is None else self.network.index(index))


def concat_channels(parts: Sequence[Channels]) -> Channels:
    """The realisations of ``parts`` (same sizes, hardware and device) one after another along the batch: [sum B].
    Noise powers become a [sum B] tensor; ``meta`` is the first part's."""
    if not parts:
        raise ValueError("parts: need at least one Channels to concatenate")
    first = parts[0]
    noise = torch.cat([p.noise_tensor() for p in parts])
    return Channels([torch.cat([p.H[i] for p in parts]) for i in range(first.num_hops)],
                    torch.cat([p.g for p in parts]), torch.cat([p.w for p in parts]), noise, dict(first.meta),
                    first.ris_hardware,
                    None if first.network is None else type(first.network).concat([p.network for p in parts]))
