"""The two call sites of classical beamforming inside the environment (initial action, phases-mode precoder).

Both go through :func:`ris_thz.beamforming.solve` when it is available and fall back to the closed forms of
:mod:`ris_thz.beamforming.linear` otherwise, so switching solvers is a change in this file only.
"""

from __future__ import annotations

import torch

from ..beamforming import linear
from ..channel import Channels
from ..system import cascaded_channel, normalize_power, phases_from_angles

Tensor = torch.Tensor


def _solve():
    try:
        from ..beamforming import solve  # type: ignore[attr-defined]
    except ImportError:  # the solver registry is not there yet
        return None
    return solve


def random_phases(batch: int, ris_elements: list[int], generator, device, dtype) -> list[Tensor]:
    """Uniform phases theta = exp(j phi), phi ~ U[0, 2 pi) (any |Phi_i(n, n)| = 1 is a valid start)."""
    real = torch.empty((), dtype=dtype).real.dtype
    return [
        phases_from_angles(2 * torch.pi * torch.rand(batch, n, generator=generator, device=device, dtype=real))
        for n in ris_elements
    ]


def random_precoder(batch: int, antennas: int, users: int, power: float, generator, device, dtype) -> Tensor:
    """F with i.i.d. CN(0, 1) entries scaled to tr(F F^H) = P_t."""
    from ..channel import complex_normal

    return normalize_power(complex_normal((batch, antennas, users), generator, device, dtype), power)


def initial_action(name: str, channels: Channels, power: float, generator) -> tuple[Tensor, list[Tensor]]:
    """a^(0) = (F, [theta_i]) for ``env.init`` (paper IV.C): random | method1 | method2."""
    B, M, K = channels.batch_size, channels.num_antennas, channels.num_users
    dev, dt = channels.device, channels.dtype
    if name == "random":
        phases = random_phases(B, channels.ris_elements, generator, dev, dt)
        return random_precoder(B, M, K, power, generator, dev, dt), phases
    solve = _solve()
    if solve is not None:
        bf = solve(name, channels, power=power, noise_power=channels.noise_tensor(), generator=generator)
        return bf.F.to(dt), [p.to(dt) for p in bf.phases]
    # Fallback until ris_thz.beamforming.solve exists: random phases, then ZF directions (Method I, equal
    # power per unit-norm null-space direction) or RZF (an approximation of Method II's max-min SINR).
    phases = random_phases(B, channels.ris_elements, generator, dev, dt)
    h_eff = cascaded_channel(channels.H, channels.g, channels.w, phases)
    if name == "method1":
        directions = linear.zf_directions(h_eff)
        directions = directions / directions.abs().square().sum(-2, keepdim=True).sqrt()
        return normalize_power(directions, power), phases
    if name == "method2":
        return linear.rzf(h_eff, power, channels.noise_tensor()), phases
    raise ValueError(f"env.init: unknown initialisation {name!r}")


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
    solve = _solve()
    if solve is None:
        raise ValueError(
            f"env.phases_precoder={name!r} needs ris_thz.beamforming.solve, which is not available; "
            "use zf_wf, zf, rzf or mrt"
        )
    # The composite channel as a RIS-free system (I = 0): solving it optimises F for the given phases.
    bf = solve(name, Channels(H=[], g=None, w=h_eff, noise_power=noise), power=power, noise_power=noise,
               generator=generator)
    return bf.F.to(h_eff.dtype)
