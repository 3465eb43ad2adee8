"""Builders: ``make_env(cfg)`` (heldout: fresh channels at each reset) and ``make_env(cfg, channels=pool)``
(online: the env serves a fixed channel set)."""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torchrl.envs import TransformedEnv

from ..channel import Channels, sample_channels, tx_power_w
from ..channel.scenario import sample_over_distances
from ..runtime import GLIBC_MMAP_CEILING_BYTES, reuse_large_allocations
from ..schema import from_mapping
from .config import EnvConfig
from .ris_env import PoolSource, RISEnv, ScenarioSource
from .transforms import build_transforms, load_or_estimate_stats

NORM_SEED_OFFSET = 7919


def _as_obj(node, cls):
    """A ``cls`` dataclass instance from a ``cls`` / another dataclass / a mapping of its fields (unknown keys
    are rejected: :func:`ris_thz.schema.from_mapping`)."""
    return from_mapping(cls, node)


def _get(cfg, key, default=None):
    try:
        value = cfg[key] if isinstance(cfg, Mapping) else getattr(cfg, key)
    except (KeyError, AttributeError):
        return default
    return default if value is None else value


def unwrap(env) -> RISEnv:
    """The :class:`RISEnv` under a TransformedEnv (or the env itself)."""
    return getattr(env, "base_env", env)


def scenario_power(scenario) -> float:
    """P_t in W (:func:`ris_thz.channel.tx_power_w`; iid: the SNR with sigma^2 = 1)."""
    return float(tx_power_w(scenario))


def scenario_sampler(scenario, device, distance_range=None):
    """``sample(n, generator) -> Channels`` for a ScenarioConfig (:func:`ris_thz.channel.sample_channels`);
    with ``distance_range`` = [lo, hi] every draw spreads its distances over the range
    (:func:`ris_thz.channel.scenario.sample_over_distances`: training over the whole cell)."""
    if distance_range:
        return lambda n, gen: sample_over_distances(scenario, n, distance_range, generator=gen, device=device)
    return lambda n, gen: sample_channels(scenario, n, generator=gen, device=device)


def make_base_env(scenario=None, env_cfg: EnvConfig | None = None, *, batch_size: int, seed: int = 0,
                  device=None, channels: Channels | None = None, power: float | None = None, csi=None,
                  estimates: Channels | None = None, distance_range=None) -> RISEnv:
    """The untransformed :class:`RISEnv` from a scenario (fresh channels) or a fixed ``channels`` pool.
    ``csi``: imperfect CSI (:class:`ris_thz.channel.csi.CSIConfig`, None = perfect); ``estimates``: with a
    pool, the BS's fixed estimate of every pool channel (then used instead of drawing one)."""
    from ..channel.config import ScenarioConfig

    env_cfg = _as_obj(env_cfg if env_cfg is not None else EnvConfig(), EnvConfig)
    device = torch.device(device or "cpu")
    if channels is not None:
        if power is None:
            if scenario is None:
                raise ValueError("power: required with a channel pool when no scenario is given")
            power = scenario_power(_as_obj(scenario, ScenarioConfig))
        channels = channels.to(device)
        source = PoolSource(channels, power, batch_size, None if estimates is None else estimates.to(device))
        source.ris_ttd = bool(_get(scenario, "ris_ttd", False)) if scenario is not None else False
        cdtype, bw = channels.dtype, float(_get(scenario, "bandwidth_hz", 12e9)) if scenario is not None else 12e9
    else:
        scenario = _as_obj(scenario, ScenarioConfig)
        if env_cfg.channel_process == "gauss_markov" and scenario.kind != "iid":
            # X_t = rho X_{t-1} + sqrt(1 - rho^2) X_new keeps the statistics only of zero-mean channels: a
            # geometric scenario's fixed LoS mean would add up in phase and the channel power would grow.
            raise ValueError("env.channel_process=gauss_markov: supported for scenario.kind=iid (zero-mean "
                             f"channels) only, got scenario.kind={scenario.kind!r}; use env.channel_process=static")
        source = ScenarioSource(scenario_sampler(scenario, device, distance_range), scenario.antennas, scenario.users,
                                [scenario.ris_elements] * scenario.num_hops,
                                scenario_power(scenario) if power is None else power)
        from ..channel.ris_hardware import hardware_from_scenario

        source.ris_hardware = hardware_from_scenario(scenario)  # b-bit phases / practical amplitude
        source.subcarriers = int(scenario.subcarriers)  # wideband OFDM: each draw holds n S rows
        source.ris_ttd = bool(scenario.ris_ttd)  # true-time-delay elements
        cdtype, bw = getattr(torch, scenario.dtype), scenario.bandwidth_hz
    return RISEnv(source, env_cfg, batch_size=batch_size, bandwidth_hz=bw, seed=seed, device=device,
                  channel_dtype=cdtype, csi=csi)


def make_env(cfg, batch_size: int | None = None, device=None, *, channels: Channels | None = None,
             stats: dict | None = None, estimates: Channels | None = None) -> TransformedEnv:
    """RISEnv + observation pipeline from the composed top-level config.

    Args:
        cfg: object with ``scenario`` (ScenarioConfig), ``env`` (EnvConfig), ``seed``, ``device`` and
            ``num_envs`` (a dataclass or a mapping).
        batch_size: B (default ``cfg.num_envs``).
        device: default ``cfg.device``.
        channels: a fixed pool (``online`` mode); None -> fresh channels from the scenario at every reset.
        stats: ObservationNorm ``{"loc", "scale"}`` to reuse (e.g. the training env's, for an eval env);
            None -> ``env.norm_stats_path`` or estimated from ``norm_samples`` channels of the scenario
            (seed ``env.norm_seed``, default ``seed + 7919``).
        estimates: with ``channels``, the BS's estimate of every pool channel (imperfect CSI); otherwise the
            env draws its estimates under ``cfg.csi`` (absent / nmse 0: perfect CSI).

    Returns:
        ``TransformedEnv`` whose ``observation`` [B, D_s] is float32 and whose ``action`` is [B, D_a].
    """
    from ..channel.config import ScenarioConfig

    env_cfg = _as_obj(_get(cfg, "env", EnvConfig()), EnvConfig)
    scenario = _get(cfg, "scenario")
    scenario = None if scenario is None else _as_obj(scenario, ScenarioConfig)  # once: both envs share it
    seed = int(_get(cfg, "seed", 0))
    device = device if device is not None else _get(cfg, "device", "cpu")
    batch_size = int(batch_size if batch_size is not None else (_get(cfg, "num_envs", None) or 1))
    csi = _get(cfg, "csi")  # imperfect CSI (ris_thz.channel.csi); None / nmse 0: perfect
    distance_range = _get(cfg, "distance_range")  # training over the cell: fresh draws spread over [lo, hi] m
    distance_range = list(distance_range) if distance_range else None
    base = make_base_env(scenario, env_cfg, batch_size=batch_size, seed=seed, device=device, channels=channels,
                         csi=csi, estimates=estimates, distance_range=distance_range)
    if env_cfg.normalization == "observation_norm" and stats is None:
        norm_seed = env_cfg.norm_seed if env_cfg.norm_seed is not None else seed + NORM_SEED_OFFSET
        if scenario is not None:
            make_stats_env = lambda: make_base_env(scenario, env_cfg, batch_size=env_cfg.norm_samples,  # noqa: E731
                                                   seed=norm_seed, device=device, power=base.power, csi=csi,
                                                   distance_range=distance_range)
        else:  # pool only: statistics of the pool itself
            make_stats_env = lambda: make_base_env(None, env_cfg, batch_size=env_cfg.norm_samples,  # noqa: E731
                                                   seed=norm_seed, device=device, channels=channels,
                                                   power=base.power, csi=csi, estimates=estimates)
        stats = load_or_estimate_stats(make_stats_env, env_cfg, norm_seed)
    env = TransformedEnv(base, build_transforms(base, env_cfg, stats))
    env.norm_stats = stats  # for checkpoints / eval envs
    obs = env.observation_spec["observation"]
    if obs.shape.numel() * obs.dtype.itemsize > GLIBC_MMAP_CEILING_BYTES:  # a per-step observation glibc would mmap
        reuse_large_allocations()  # every step (ris_thz.runtime: why); smaller envs leave the allocator alone
    return env
