"""The two call sites of classical beamforming inside the environment (initial action, phases-mode precoder).

Closed forms come from :mod:`ris_thz.beamforming.linear`, everything else from :func:`ris_thz.beamforming.solve`.
"""

from __future__ import annotations

import torch

from ..beamforming import linear, solve
from ..beamforming.wmmse import unrolled_iterations, unrolled_wmmse
from ..channel import Channels
from ..system import normalize_power, random_phases

Tensor = torch.Tensor


def random_precoder(batch: int, antennas: int, users: int, power: float, generator, device, dtype) -> Tensor:
    """F with i.i.d. CN(0, 1) entries scaled to tr(F F^H) = P_t."""
    from ..channel import complex_normal

    return normalize_power(complex_normal((batch, antennas, users), generator, device, dtype), power)


def initial_action(name: str, channels: Channels, power: float, generator) -> tuple[Tensor, list[Tensor]]:
    """a^(0) = (F, [theta_i]) for ``env.init`` (paper IV.C): random | method1 | method2."""
    B, M, K = channels.batch_size, channels.num_antennas, channels.num_users
    dev, dt = channels.device, channels.dtype
    if name == "random":
        phases = random_phases(B, channels.ris_elements, generator=generator, device=dev, dtype=dt)
        return random_precoder(B, M, K, power, generator, dev, dt), phases
    if name not in ("method1", "method2"):
        raise ValueError(f"env.init: unknown initialisation {name!r}")
    bf = solve(name, channels, power=power, noise_power=channels.noise_tensor(), generator=generator)
    return bf.F.to(dt), [p.to(dt) for p in bf.phases]


def precoder_for_phases(name: str, h_eff: Tensor, power: float, noise: Tensor, generator=None) -> Tensor:
    """F for a fixed composite channel h_eff [B, K, M] (``action_mode=phases``), tr(F F^H) = P_t."""
    if name == "zf_wf":  # the water-filling powers already sum to P_t
        return linear.zf_water_filling(h_eff, power, noise)
    if name == "zf":
        return linear.zf(h_eff, power)
    if name == "rzf":
        return linear.rzf(h_eff, power, noise)
    if name == "mrt":
        return linear.mrt(h_eff, power)
    steps = unrolled_iterations(name)
    if steps is not None:  # wmmse<T>: T unrolled (differentiable) WMMSE steps from RZF
        return unrolled_wmmse(h_eff, steps, power, noise)
    # The composite channel as a RIS-free system (I = 0): solving it optimises F for the given phases.
    bf = solve(name, Channels(H=[], g=None, w=h_eff, noise_power=noise), power=power, noise_power=noise,
               generator=generator)
    return bf.F.to(h_eff.dtype)
