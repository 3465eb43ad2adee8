"""The held-out channel set: one function draws it, one rule gives its seed.

Every scheme and every learner of a run is scored on the same channels. A training run's set uses the seed
``seed + budget.eval_seed_offset`` (:func:`heldout_seed`), a stream that training never draws from.
"""

from __future__ import annotations

import torch

import math

from ..channel import Channels, make_generator, sample_channels, tx_power_w
from ..channel.config import ScenarioConfig, as_scenario_config
from ..beamforming.base import ones_phases
from ..system import cascaded_channel

MIN_SNR_DB = -70.0  # below: rates < 1e-7 bit/s/Hz (float32 resolution) and WMMSE / AO break down (NaN at ~-76 dB)


def heldout_channels(scenario: ScenarioConfig, num_channels: int, seed: int, device) -> Channels:
    """``num_channels`` seeded realisations: the same seed gives the same channels for every scheme and run.
    A degenerate set (the received SNR below :data:`MIN_SNR_DB`) is refused by :func:`check_channel_range`.
    Wideband (``subcarriers`` > 1): the band of :func:`wideband_heldout` (B S rows), whose draws its carrier
    channels share. A channel-set scenario (``file``, ``raytraced``) serves the held-out split of its file."""
    if int(as_scenario_config(scenario).subcarriers) > 1:
        return wideband_heldout(scenario, num_channels, seed, device)[0]
    channels = sample_channels(scenario, int(num_channels), generator=make_generator(int(seed), device),
                               device=device, split="heldout")
    check_channel_range(channels, scenario)
    return channels


def wideband_heldout(scenario, num_channels: int, seed: int, device) -> tuple[Channels, Channels]:
    """(band, centre): ``num_channels`` seeded wideband realisations (B S rows) and the same draws at f_c (B rows);
    the same seed gives the same channels for every scheme and run (:func:`heldout_channels` returns this
    ``band``)."""
    from ..channel.wideband import sample_wideband

    scenario = as_scenario_config(scenario)
    band, centre = sample_wideband(scenario, int(num_channels), generator=make_generator(int(seed), device),
                                   device=device)
    check_channel_range(band, scenario)
    return band, centre


def check_channel_range(channels: Channels, scenario: ScenarioConfig) -> None:
    """ValueError naming ``distance`` when a channel realisation carries no signal: the best single-antenna
    received SNR P_t |h_k,m|^2 / sigma^2 over users and antennas, with theta = 1 (direct and cascaded paths),
    below :data:`MIN_SNR_DB` -- e.g. ``distance=1e9``, where spreading and molecular absorption underflow every
    link to 0. Every scheme's rate there is 0, and the ZF / MMSE Gram matrices would be singular."""
    scenario = as_scenario_config(scenario)
    if scenario.kind == "iid":
        return
    theta = ones_phases(channels.batch_size, channels.ris_elements, channels.w.dtype, channels.device)
    h = cascaded_channel(channels.H, channels.g, channels.w, theta).to(torch.complex128)
    gain = h.abs().square().flatten(1).amax(-1) * tx_power_w(scenario) / channels.noise_tensor().double()
    worst = float(gain.min())
    if not math.isfinite(worst) or worst <= 10.0 ** (MIN_SNR_DB / 10.0):
        snr = "-inf" if worst <= 0 else f"{10 * math.log10(worst):.0f}" if math.isfinite(worst) else "nan"
        raise ValueError(f"distance: at {scenario.distance_m:g} m the received SNR is {snr} dB (< {MIN_SNR_DB:g} dB: "
                         "spreading loss and molecular absorption leave no usable signal: rates below float32 resolution, WMMSE and AO would return NaN); "
                         "use a shorter distance (or a lower frequency_hz / extra_loss_db)")


def heldout_seed(cfg) -> int:
    """Seed of a training config's held-out set: ``seed + budget.eval_seed_offset``."""
    return int(cfg.seed) + int(cfg.budget.eval_seed_offset)


def heldout_set(cfg, device: torch.device) -> tuple[Channels, int]:
    """(channels, seed) of a training config: ``budget.eval_channels`` draws with :func:`heldout_seed`."""
    seed = heldout_seed(cfg)
    return heldout_channels(as_scenario_config(cfg.scenario), int(cfg.budget.eval_channels), seed, device), seed
