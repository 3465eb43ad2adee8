"""Batched TorchRL environment of the multi-hop RIS hybrid-beamforming problem (paper Section IV.B).

One environment instance simulates ``B`` independent systems at once (``batch_size=[B]``). Each step:

1. the raw action a_t [B, D_a] (IV.B.2) is decoded into complex F [B, M, K] and theta_i [B, N_i] with the
   layout of :mod:`ris_thz.envs.layout` (D_a = 2MK + 2 sum_i N_i, or 2 sum_i N_i in ``phases`` mode);
2. it is mapped to the closest feasible action: tr(F F^H) = P_t (:func:`ris_thz.system.normalize_power`)
   and |theta_n| = 1 (:func:`ris_thz.system.project_unit_modulus`), constraint of eq. (BD_1); with RIS
   hardware (``Channels.ris_hardware``: b-bit phases, practical amplitude) theta_i is what the RIS
   realises, :func:`ris_thz.system.feasible_phases`: the reward is that of the realised action and
   ``prev_action`` holds the realised theta. A DDPG critic is trained on the action the actor emitted
   (continuous, commanded phases) against the reward of its realisation; the critic-free trainer differentiates
   through the quantiser by the straight-through estimator (``project(..., straight_through=True)``);
3. the reward is the sum rate C (eq. sys_6, bit/s/Hz) of the feasible action, minus the optional
   direction-change penalty (IV.B.3);
4. the next state (IV.B.1) is (F_t, Phi_t, channels), the channels being fixed within an episode
   (``static``) or following a Gauss-Markov process.

The simulator state is complex and lives in the environment (``self._H`` ...); the tensordict carries
zero-copy float real views ``[..., 2]`` (TorchRL specs cannot be complex), so
``torch.view_as_complex(td["channels", "H_1"])`` is the exact complex channel -- with imperfect CSI (``csi=``,
:mod:`ris_thz.channel.csi`) the BS's estimate of it: every observed channel key holds the estimate, the reward and
``sum_rate`` / ``user_rates`` are the true channels'. Keys (I > 0):

=============================  ======================  ==============================================
key                            shape                   meaning
=============================  ======================  ==============================================
("channels", "H_i")            [B, N_i, N_{i-1}, 2]    hop i (N_0 = M), i = 1..I
("channels", "g")              [B, K, N_I, 2]          last RIS -> users
("channels", "w")              [B, K, M, 2]            direct BS -> users
("channels", "noise_power")    [B]                     sigma_n^2 in W
("prev_action", "F")           [B, M, K, 2]            feasible F of the last step (F^(t-1))
("prev_action", "theta_i")     [B, N_i, 2]             feasible diag(Phi_i^(t-1))
("cascaded", "h_eff")          [B, K, M, 2]            ``observation=cascaded`` only: composite channel
("cascaded", "L_i"/"R_i")      [B, K, N_i, 2]/[B, N_i, M, 2]  per-hop factors, h_eff = L_i diag(theta_i) R_i + ...
"sum_rate", "throughput"       [B]                     C in bit/s/Hz and C x bandwidth in bit/s
"user_rates"                   [B, K]                  R_k in bit/s/Hz
"direction_change"             [B]                     d_t of the penalty (0 at reset)
"action"                       [B, D_a]                Bounded(-1, 1); any finite value is accepted
"reward"                       [B, 1]                  C - lambda d_t
"done"/"terminated"/"truncated" [B, 1]                 truncated at t = T, never terminated
=============================  ======================  ==============================================

Wideband OFDM (``scenario.subcarriers`` S > 1, geometric scenarios, ``env.action_mode=phases``): the
served channels are the folded wideband :class:`~ris_thz.channel.Channels` of :mod:`ris_thz.channel.wideband`
(B S rows, row b S + s); the action is one set of RIS phases per env b, realised by the RIS hardware
(:func:`ris_thz.system.feasible_phases`) and tied over its S rows (:func:`ris_thz.system.tie_phases`: a
frequency-flat RIS); the precoder is ``env.phases_precoder`` on every subcarrier row (OFDM); the reward is the
band rate R = (1 / S) sum_s C_s (:func:`ris_thz.system.subcarrier_mean`, the formula of
:func:`ris_thz.beamforming.wideband.band_rate`), ``sum_rate`` = R, ``user_rates`` [B, K] the band means of R_k
and ``throughput`` = bandwidth x R. The state shows the subcarriers ``env.wideband_observation`` picks
(:func:`observed_subcarriers`): ``center`` keeps every key's shape above (the channels of subcarrier S // 2);
``edges`` / ``all`` give ``("channels", "H_i" | "g" | "w")`` and ``("prev_action", "F")`` a subcarrier axis,
e.g. ("channels", "H_i") [B, S_obs, N_i, N_{i-1}, 2] (``noise_power`` stays [B]: sigma^2 of the whole band);
``prev_action`` theta_i is [B, N_i, 2] (one RIS profile). ``channels()`` returns the B S served rows.
Unsupported with S > 1 (ValueError): ``action_mode=full``, ``init`` other than random, ``observation=cascaded``,
``residual``, imperfect CSI.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..beamforming.wideband import ttd_rows
from ..beamforming.wmmse import unrolled_iterations
from ..channel import Channels
from ..channel.csi import CSI_SEED_OFFSET, as_csi_config, estimate_channels
from ..channel.random import real_dtype
from ..channel.ris_hardware import IDEAL
from ..channel.wideband import subcarriers_of
from ..system import (cascaded_channel, feasible_phases, hop_factors, normalize_power, random_phases, subcarrier_mean,
                      throughput_bps, tie_phases, user_rates)
from ..schema import Checks
from .config import EnvConfig, resolve_auto
from .layout import features_to_complex
from .solvers import initial_action, precoder_for_phases, random_precoder

Tensor = torch.Tensor


# ---- channel sources -------------------------------------------------------------------------------------
class ScenarioSource:
    """Fresh channels at every reset (``heldout``): ``sample(n, generator) -> Channels`` of n draws."""

    def __init__(self, sample: Callable[[int, torch.Generator], Channels], antennas: int, users: int,
                 ris_elements: list[int], power: float):
        self.sample, self.power = sample, float(power)
        self.antennas, self.users, self.ris_elements = antennas, users, list(ris_elements)
        self.can_sample = True
        self.ris_hardware = IDEAL  # the factory sets the scenario's
        self.subcarriers = 1  # S of a wideband scenario: each draw holds n S rows; the factory sets it

    def draw(self, env_ids: Tensor, generator: torch.Generator) -> Channels:
        return self.sample(int(env_ids.numel()), generator)


class PoolSource:
    """A fixed channel set (``online``): env b serves pool[b], pool[b + B], ... at its successive resets
    (modulo the pool size P). With P = B, env b always serves channel b (fixed evaluation channels).
    A wideband pool (``meta["subcarriers"]`` S > 1, P S rows) serves realisation p as its rows p S .. p S + S - 1."""

    def __init__(self, channels: Channels, power: float, batch_size: int, estimates: Channels | None = None):
        self.pool, self.power = channels, float(power)
        self.estimates, self.last_index = estimates, None  # imperfect CSI: the BS's estimate of pool[b]
        self.antennas, self.users = channels.num_antennas, channels.num_users
        self.ris_elements = channels.ris_elements
        self.ris_hardware = channels.ris_hardware
        self.subcarriers = subcarriers_of(channels)  # rows p S + s
        self.batch_size = batch_size
        self.can_sample = False
        self.cursor = torch.arange(batch_size, device=channels.device)

    def draw(self, env_ids: Tensor, generator: torch.Generator) -> Channels:
        env_ids = env_ids.to(self.cursor.device)
        S = self.subcarriers
        idx = self.cursor[env_ids] % (self.pool.batch_size // S)
        self.cursor[env_ids] += self.batch_size
        self.last_index = idx
        return self.pool[idx] if S == 1 else self.pool[subcarrier_rows(idx, S)]

    def rewind(self) -> None:
        self.cursor = torch.arange(self.batch_size, device=self.cursor.device)


def subcarrier_rows(env_ids: Tensor, subcarriers: int) -> Tensor:
    """The rows b S + s, s = 0 .. S - 1, of realisations ``env_ids`` [n] in a folded wideband Channels: [n S]."""
    S = int(subcarriers)
    return (env_ids.reshape(-1, 1) * S + torch.arange(S, device=env_ids.device)).reshape(-1)


def observed_subcarriers(subcarriers: int, mode: str) -> list[int]:
    """Subcarrier indices the state shows (``env.wideband_observation``): ``center`` [S // 2]; ``edges``
    [0, S // 2, S - 1] (duplicates dropped); ``all`` [0 .. S - 1]. S = 1: [0]."""
    S = int(subcarriers)
    if mode == "all":
        return list(range(S))
    if mode == "edges":
        return sorted({0, S // 2, S - 1})
    return [S // 2]


def validate_env_config(cfg: EnvConfig, *, antennas: int, users: int, num_hops: int,
                        can_sample: bool = True, subcarriers: int = 1, csi_nmse: float = 0.0) -> None:
    """Reject impossible combinations with a message that names the keys."""
    from .config import (ACTION_MODES, CHANNEL_PROCESSES, DTYPES, INITS, LAYOUTS, NORMALIZATIONS,
                         OBSERVATIONS, PHASES_PRECODERS, REWARD_BASELINES, WIDEBAND_OBSERVATIONS)

    for key, value, allowed in (
        ("action_mode", cfg.action_mode, ACTION_MODES), ("phases_precoder", cfg.phases_precoder, PHASES_PRECODERS),
        ("init", cfg.init, INITS), ("channel_process", cfg.channel_process, CHANNEL_PROCESSES),
        ("normalization", cfg.normalization, NORMALIZATIONS), ("observation", cfg.observation, OBSERVATIONS),
        ("layout", cfg.layout, LAYOUTS), ("dtype", cfg.dtype, DTYPES),
        ("reward_baseline", cfg.reward_baseline, REWARD_BASELINES),
        ("wideband_observation", cfg.wideband_observation, WIDEBAND_OBSERVATIONS),
    ):
        if value not in allowed and not (key == "phases_precoder" and unrolled_iterations(value) is not None):
            raise ValueError(f"env.{key}: expected one of {list(allowed)}, got {value!r}")
    if int(cfg.episode_steps) < 1:
        raise ValueError(f"env.episode_steps: must be >= 1, got {cfg.episode_steps}")
    Checks({"env": {f.name: getattr(cfg, f.name) for f in dataclasses.fields(EnvConfig)}}).fields(EnvConfig, "env")
    if cfg.init == "method1" and users > antennas:
        raise ValueError(
            f"env.init=method1 needs users <= antennas (SVD null space per user), got users K={users} > "
            f"antennas M={antennas}; use env.init=method2 or random"
        )
    if cfg.action_mode == "phases":
        if num_hops == 0:
            raise ValueError("env.action_mode=phases needs at least one RIS (scenario.num_hops >= 1); "
                             "with num_hops=0 use env.action_mode=full")
        if cfg.phases_precoder in ("zf_wf", "zf", "method1") and users > antennas:
            raise ValueError(
                f"env.phases_precoder={cfg.phases_precoder} needs users <= antennas, got users K={users} > "
                f"antennas M={antennas}; use env.phases_precoder=rzf, wmmse or method2"
            )
    if cfg.residual and not cfg.observe_prev_action:
        raise ValueError("env.residual=true corrects the previous action, so it needs env.observe_prev_action=true")
    if cfg.reward_baseline != "none" and num_hops == 0:
        raise ValueError("env.reward_baseline=theta_one needs at least one RIS (scenario.num_hops >= 1)")
    if cfg.channel_process == "gauss_markov" and not can_sample:
        raise ValueError("env.channel_process=gauss_markov needs a channel sampler (a scenario); a fixed "
                         "channel pool (online mode) only supports env.channel_process=static")
    if int(subcarriers) > 1:  # wideband OFDM: the phases-mode env only
        for key, value, allowed in (("action_mode", cfg.action_mode, "phases"), ("init", cfg.init, "random"),
                                    ("observation", cfg.observation, "full")):
            if value != allowed:
                raise ValueError(f"env.{key}: with subcarriers={subcarriers} (wideband) only env.{key}={allowed} "
                                 f"is supported, got {value!r}")
        if cfg.residual:
            raise ValueError(f"env.residual: with subcarriers={subcarriers} (wideband) only env.residual=false "
                             "is supported")
        if csi_nmse > 0:
            raise ValueError(f"csi_nmse: with subcarriers={subcarriers} (wideband) only perfect CSI (csi_nmse=0) is "
                             f"supported by the env, got {csi_nmse:g}")
    if cfg.norm_samples < 2 and cfg.normalization == "observation_norm":
        raise ValueError(f"env.norm_samples: must be >= 2 for env.normalization=observation_norm, "
                         f"got {cfg.norm_samples}")


class RISEnv(EnvBase):
    """Batched multi-hop RIS beamforming environment (see the module docstring for keys and shapes).

    Args:
        source: :class:`ScenarioSource` (fresh channels at each reset) or :class:`PoolSource` (fixed set).
        cfg: :class:`EnvConfig`.
        batch_size: B, number of systems simulated at once.
        bandwidth_hz: for the ``throughput`` entry (bit/s).
        seed: seed of the environment's generator (channels, random initial actions).
        device: torch device of every tensor.
        csi: imperfect CSI (:class:`ris_thz.channel.csi.CSIConfig`; None = perfect): the observation and the
            phases-mode precoder (and ``env.init``'s solvers) see the BS's estimate of the channels, drawn once
            per channel draw from the env's own error generator (seed + ``CSI_SEED_OFFSET``) or taken from a
            pool's ``estimates``; the reward and ``sum_rate`` are those of the true channels.
    """

    batch_locked = True

    def __init__(self, source, cfg: EnvConfig, *, batch_size: int, bandwidth_hz: float = 12e9,
                 seed: int | None = 0, device=None, channel_dtype: torch.dtype = torch.complex64, csi=None):
        M, K, Ns = source.antennas, source.users, list(source.ris_elements)
        cfg = resolve_auto(cfg, users=K, antennas=M)
        S = int(getattr(source, "subcarriers", 1))
        validate_env_config(cfg, antennas=M, users=K, num_hops=len(Ns), can_sample=source.can_sample,
                            subcarriers=S, csi_nmse=float(as_csi_config(csi).nmse))
        super().__init__(device=device, batch_size=torch.Size([int(batch_size)]))
        self.cfg, self.source = cfg, source
        self.M, self.K, self.Ns, self.I = M, K, Ns, len(Ns)
        self.power, self.bandwidth_hz = float(source.power), float(bandwidth_hz)
        self.cdtype = channel_dtype
        self.rdtype = real_dtype(channel_dtype)
        self.adtype = getattr(torch, cfg.dtype)
        self.T = int(cfg.episode_steps)
        self.full = cfg.action_mode == "full"
        self.action_dim = (2 * M * K if self.full else 0) + 2 * sum(Ns)
        self.ris_hardware = getattr(source, "ris_hardware", IDEAL)  # what the RIS realises
        self.S = S  # subcarriers: the served channels hold B S rows, row b S + s
        self.ris_ttd = bool(getattr(source, "ris_ttd", False))  # true-time-delay elements (scenario.ris_ttd)
        if self.ris_ttd and (S == 1 or not self.ris_hardware.is_ideal):
            raise ValueError("scenario.ris_ttd: true-time-delay elements need subcarriers > 1 and ideal RIS hardware "
                             f"(phase_bits=0, ris_amplitude=ideal), got subcarriers={S}, "
                             f"phase_bits={self.ris_hardware.phase_bits}, ris_amplitude={self.ris_hardware.amplitude}")
        self.obs_subcarriers = observed_subcarriers(S, cfg.wideband_observation) if S > 1 else [0]
        # more than one observed subcarrier: a subcarrier axis after the batch axis in the observed keys
        self.obs_axis = len(self.obs_subcarriers) > 1
        self._meta: dict = {}
        self._rng = torch.Generator(device=self.device)
        self.csi = as_csi_config(csi)
        self._csi_rng = torch.Generator(device=self.device)  # the estimation error's own stream
        self._est: Channels | None = None  # the BS's estimate of the served channels; None = perfect CSI
        self._set_seed(0 if seed is None else seed)
        self._H: list[Tensor] | None = None
        self._make_specs()

    # ---- specs -------------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        B, M, K, Ns, dev = self.batch_size[0], self.M, self.K, self.Ns, self.device

        def u(*shape, dtype=None):
            return Unbounded(shape=(B, *shape), dtype=dtype or self.rdtype, device=dev)

        sub = (len(self.obs_subcarriers),) if self.obs_axis else ()  # wideband: observed subcarriers' axis
        chans = {f"H_{i + 1}": u(*sub, n, prev, 2) for i, (n, prev) in enumerate(zip(Ns, [M] + Ns[:-1]))}
        if self.I:
            chans["g"] = u(*sub, K, Ns[-1], 2)
        chans.update(w=u(*sub, K, M, 2), noise_power=u())
        prev = {"F": u(*sub, M, K, 2)}
        prev.update({f"theta_{i + 1}": u(n, 2) for i, n in enumerate(Ns)})
        obs = {
            "channels": Composite(chans, shape=(B,), device=dev),
            "prev_action": Composite(prev, shape=(B,), device=dev),
            "sum_rate": u(), "throughput": u(), "user_rates": u(K), "direction_change": u(),
        }
        if self.cfg.observation == "cascaded":
            casc = {"h_eff": u(K, M, 2)}
            for i, n in enumerate(Ns):
                casc[f"L_{i + 1}"] = u(K, n, 2)
                casc[f"R_{i + 1}"] = u(n, M, 2)
            obs["cascaded"] = Composite(casc, shape=(B,), device=dev)
        self.observation_spec = Composite(obs, shape=(B,), device=dev)
        self.action_spec = Bounded(-1.0, 1.0, shape=(B, self.action_dim), dtype=self.adtype, device=dev)
        self.reward_spec = Unbounded(shape=(B, 1), dtype=self.rdtype, device=dev)
        flag = Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(B,),
                                   device=dev)

    # ---- seeding -----------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self._rng.manual_seed(int(seed))
        self._csi_rng.manual_seed(int(seed) + CSI_SEED_OFFSET)
        if isinstance(self.source, PoolSource):
            self.source.rewind()

    # ---- action decoding / feasibility -------------------------------------------------------------------
    def decode_action(self, action: Tensor) -> tuple[Tensor | None, list[Tensor]]:
        """Raw reals [B, D_a] -> (F [B, M, K] or None in phases mode, [theta_i [B, N_i]]), not projected."""
        layout, parts, offset = self.cfg.layout, [], 0
        shapes = ([(self.M, self.K)] if self.full else []) + [(n,) for n in self.Ns]
        for shape in shapes:
            width = 2 * math.prod(shape)
            parts.append(features_to_complex(action[..., offset:offset + width], shape, layout))
            offset += width
        return (parts[0] if self.full else None), (parts[1:] if self.full else parts)

    def _feasible_precoder(self, F: Tensor) -> Tensor:
        """tr(F F^H) = P_t; an all-zero F becomes the equal-power matrix (documented guard)."""
        zero = F.abs().square().sum((-2, -1), keepdim=True) == 0
        F = torch.where(zero, torch.ones_like(F), F)
        return normalize_power(F, self.power)

    def project(self, action: Tensor, F_prev: Tensor | None = None, theta_prev: list[Tensor] | None = None,
                h: tuple | None = None, precoder: str | None = None,
                straight_through: bool = False) -> tuple[Tensor, list[Tensor], Tensor]:
        """Feasible (F, [theta_i], h_eff) of a raw action for the current channels (or ``h`` = (H, g, w, noise));
        wideband (S > 1): theta_i [B, N_i] (one profile per env), F [B S, M, K] and h_eff [B S, K, M] per
        subcarrier row (:meth:`band_rates` turns them into the band rate);
        ``precoder`` replaces ``env.phases_precoder`` in phases mode (a learner's differentiable choice);
        ``straight_through``: b-bit phases pass gradients by the straight-through estimator (the values are
        the realised ones either way, :func:`ris_thz.system.feasible_phases`)."""
        H, g, w, noise = h if h is not None else (self._H, self._g, self._w, self._noise)
        action = action.to(self.rdtype)
        F_raw, theta_raw = self.decode_action(action)
        if self.cfg.residual:
            a = self.cfg.residual_scale
            theta_raw = [tp + a * t for tp, t in zip(theta_prev, theta_raw)]
            if F_raw is not None:
                F_raw = F_prev / self.power ** 0.5 + a * F_raw
        theta = [feasible_phases(t, self.ris_hardware, straight_through) for t in theta_raw]
        # wideband: one (realised) profile per env on all its S subcarrier rows (a frequency-flat RIS)
        h_eff = cascaded_channel(H, g, w, self._band_phases(theta))
        if self.full:
            F = self._feasible_precoder(F_raw)
        else:  # imperfect CSI: the precoder is designed on the estimate, h_eff (the score) is the truth's
            est = self._est if h is None else None
            h_design = h_eff if est is None else cascaded_channel(est.H, est.g, est.w, theta)
            F = precoder_for_phases(precoder or self.cfg.phases_precoder, h_design, self.power, noise, self._rng)
        return F, theta, h_eff

    def band_rates(self, h_eff: Tensor, F: Tensor, noise: Tensor | None = None) -> Tensor:
        """User rates [B, K] (bit/s/Hz) of a feasible action: R_k = log2(1 + rho_k) (eq. sys_6); wideband, the
        mean over each env's S subcarrier rows, (1 / S) sum_s R_{k,s} (:func:`ris_thz.system.subcarrier_mean`),
        so that ``.sum(-1)`` is the band rate of :func:`ris_thz.beamforming.wideband.band_rate`."""
        return subcarrier_mean(user_rates(h_eff, F, self._noise if noise is None else noise), self.S)

    def baseline_rate(self, channels: Channels, estimate: Channels | None = None) -> Tensor:
        """C_0 [n] of ``env.reward_baseline=theta_one``: theta = 1 with the closed-form precoder (designed on
        ``estimate`` under imperfect CSI, scored on ``channels``); wideband: the band rate over the S rows."""
        ones = [torch.ones(channels.batch_size, n, dtype=self.cdtype, device=self.device) for n in self.Ns]
        if not self.ris_hardware.is_ideal:  # theta = 1 as the RIS realises it (practical amplitude beta(0))
            ones = [feasible_phases(t, self.ris_hardware) for t in ones]
        h0 = cascaded_channel(list(channels.H), channels.g, channels.w, ones)
        noise = channels.noise_tensor().to(self.device, self.rdtype)
        h0_design = h0 if estimate is None else cascaded_channel(list(estimate.H), estimate.g, estimate.w, ones)
        # phases_precoder is concrete here (resolve_auto): zf_wf for K <= M, else rzf, unless set explicitly
        F0 = precoder_for_phases(self.cfg.phases_precoder, h0_design, self.power, noise, self._rng)
        return subcarrier_mean(user_rates(h0, F0, noise).sum(-1), self.S).to(self.rdtype)

    # ---- observation -------------------------------------------------------------------------------------
    def _output(self, rates: Tensor, change: Tensor, h_eff: Tensor) -> TensorDict:
        vr = torch.view_as_real
        B, dev = self.batch_size, self.device
        est = self._est  # imperfect CSI: the state holds what the BS knows (the estimate), never the truth
        obs_H, obs_g, obs_w = (self._H, self._g, self._w) if est is None else (est.H, est.g, est.w)
        pick = self._observed if self.S > 1 else (lambda x: x)  # wideband: the observed subcarriers' rows
        chans = {f"H_{i + 1}": vr(pick(h)) for i, h in enumerate(obs_H)}
        if self.I:
            chans["g"] = vr(pick(obs_g))
        chans.update(w=vr(pick(obs_w)), noise_power=self._noise if self.S == 1 else self._noise[::self.S])
        prev = {"F": vr(pick(self._F))}
        prev.update({f"theta_{i + 1}": vr(t) for i, t in enumerate(self._theta)})
        sr = rates.sum(-1)
        out = {
            "channels": TensorDict(chans, batch_size=B, device=dev),
            "prev_action": TensorDict(prev, batch_size=B, device=dev),
            "sum_rate": sr, "throughput": throughput_bps(sr, self.bandwidth_hz), "user_rates": rates,
            "direction_change": change,
        }
        if self.cfg.observation == "cascaded":
            # h_eff of the *next* state: current (possibly just evolved) channels at the last phases.
            h_next = h_eff if self.cfg.channel_process == "static" and est is None else cascaded_channel(
                obs_H, obs_g, obs_w, self._theta)
            casc = {"h_eff": vr(h_next)}
            for i in range(self.I):  # h_eff = (L_i * theta_i) @ R_i + w for each hop i
                R_i, L_i = hop_factors(obs_H, obs_g, self._theta, i)
                casc[f"L_{i + 1}"] = vr(L_i)
                casc[f"R_{i + 1}"] = vr(R_i)
            out["cascaded"] = TensorDict(casc, batch_size=B, device=dev)
        return TensorDict(out, batch_size=B, device=dev)

    def _observed(self, x: Tensor) -> Tensor:
        """Rows [B S, ...] -> the observed subcarriers [B, S_obs, ...], or [B, ...] for one (``center``)."""
        x = x.reshape(-1, self.S, *x.shape[1:])[:, self.obs_subcarriers]
        return x if self.obs_axis else x[:, 0]

    # ---- reset / step ------------------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.batch_size[0]
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys() and self._H is not None:
            mask = tensordict.get("_reset").reshape(B)
            if bool(mask.all()):
                mask = None
        ids = torch.arange(B, device=self.device) if mask is None else mask.nonzero().squeeze(-1)
        new = self.source.draw(ids, self._rng).to(self.device, self.cdtype)
        est = self._estimate(new)  # None = perfect CSI
        if self.S == 1:
            F0, theta0 = initial_action(self.cfg.init, new if est is None else est, self.power, self._rng)
        else:  # wideband (env.init=random): one random profile per env, a random precoder per subcarrier row
            theta0 = random_phases(ids.numel(), self.Ns, generator=self._rng, device=self.device, dtype=self.cdtype)
            F0 = random_precoder(new.batch_size, self.M, self.K, self.power, self._rng, self.device, self.cdtype)
        if not self.ris_hardware.is_ideal:  # the initial phases as the RIS realises them
            theta0 = [feasible_phases(t, self.ris_hardware) for t in theta0]
        base0 = self.baseline_rate(new, est) if self.cfg.reward_baseline != "none" else None
        rows = ids if self.S == 1 else subcarrier_rows(ids, self.S)  # the channels' / precoders' rows
        if self.S > 1:
            self._meta = dict(new.meta)
        if mask is None:
            self._baseline = base0
            self._est = est
            self._H, self._g, self._w = list(new.H), new.g, new.w
            self._noise = new.noise_tensor().to(self.rdtype)
            self._F, self._theta = F0, list(theta0)
            self._t = torch.zeros(B, dtype=torch.long, device=self.device)
        else:  # partial reset: new tensors (views handed out earlier must not change)
            def put(old: Tensor, part: Tensor, where: Tensor = ids) -> Tensor:
                out = old.clone()
                out[where] = part.to(old.dtype)
                return out

            self._H = [put(o, n, rows) for o, n in zip(self._H, new.H)]
            self._g, self._w = put(self._g, new.g, rows), put(self._w, new.w, rows)
            self._noise = put(self._noise, new.noise_tensor(), rows)
            self._F = put(self._F, F0, rows)
            self._theta = [put(o, n) for o, n in zip(self._theta, theta0)]
            self._t = put(self._t, torch.zeros_like(ids))
            if base0 is not None:
                self._baseline = put(self._baseline, base0)
            if est is not None:
                self._est = dataclasses.replace(self._est, H=[put(o, n) for o, n in zip(self._est.H, est.H)],
                                                g=put(self._est.g, est.g), w=put(self._est.w, est.w),
                                                noise_power=self._noise)
        h_eff = cascaded_channel(self._H, self._g, self._w, self._band_phases(self._theta))
        rates = self.band_rates(h_eff, self._F)
        out = self._output(rates, torch.zeros(B, dtype=self.rdtype, device=self.device), h_eff)
        false = torch.zeros(B, 1, dtype=torch.bool, device=self.device)
        out.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return out

    def check_action(self, action: Tensor) -> Tensor:
        """Shape [B, D_a] and finiteness (ValueError with the expected shape / the guard's name)."""
        expected = (self.batch_size[0], self.action_dim)
        if tuple(action.shape) != expected:
            mode = "2MK + 2 sum_i N_i" if self.full else "2 sum_i N_i"
            raise ValueError(f"action: expected shape {list(expected)} ([B, D_a], D_a = {mode} = "
                             f"{self.action_dim} for env.action_mode={self.cfg.action_mode}), got {list(action.shape)}")
        if self.cfg.check_actions:
            # min and max are NaN / +-inf iff some entry is: one reduction instead of a [B, D_a] bool mask
            # (12x faster at B = 1024; the env's hottest check)
            if not bool(torch.isfinite(torch.stack(torch.aminmax(action))).all()):
                raise ValueError("action: contains NaN or inf (set env.check_actions=false to map non-finite "
                                 "entries to 0 instead)")
        else:
            action = torch.nan_to_num(action, nan=0.0, posinf=0.0, neginf=0.0)
        return action

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self.check_action(tensordict.get("action"))
        F_prev, theta_prev = self._F, self._theta
        F, theta, h_eff = self.project(action, F_prev, theta_prev)
        rates = self.band_rates(h_eff, F)  # [B, K]; wideband: the band means over the S subcarriers
        change = subcarrier_mean((F - F_prev).abs().square().sum((-2, -1)) / self.power, self.S)
        for t, tp, n in zip(theta, theta_prev, self.Ns):
            change = change + (t - tp).abs().square().sum(-1) / n
        reward = rates.sum(-1) - self.cfg.reward_penalty * change if self.cfg.reward_penalty else rates.sum(-1)
        if self.cfg.reward_baseline != "none":
            reward = reward - self._baseline
        self._F, self._theta = F, theta
        if self.cfg.channel_process == "gauss_markov":
            self._evolve_channels()
            if self.cfg.reward_baseline != "none":  # the next step's baseline is that of the evolved channels
                self._baseline = self.baseline_rate(self.channels(), self._est)
        self._t = self._t + 1
        out = self._output(rates, change, h_eff)
        truncated = (self._t >= self.T).unsqueeze(-1)
        out.update({"reward": reward.unsqueeze(-1).to(self.rdtype), "done": truncated,
                    "terminated": torch.zeros_like(truncated), "truncated": truncated.clone()})
        return out

    def _evolve_channels(self) -> None:
        """Gauss-Markov: X_t = rho X_{t-1} + sqrt(1 - rho^2) X_new for every link (new tensors).

        Exact for zero-mean (iid) channels only; the factory rejects geometric scenarios (LoS mean)."""
        rho = float(self.cfg.correlation)
        B = self.batch_size[0]
        fresh = self.source.draw(torch.arange(B, device=self.device), self._rng).to(self.device, self.cdtype)
        c = (1.0 - rho * rho) ** 0.5
        self._H = [rho * h + c * n for h, n in zip(self._H, fresh.H)]
        if self.I:
            self._g = rho * self._g + c * fresh.g
        self._w = rho * self._w + c * fresh.w
        if self._est is not None:  # a new channel, a new estimate of it
            self._est = self._estimate(self.channels())

    # ---- resume ------------------------------------------------------------------------------------------
    _RUN_TENSORS = ("_g", "_w", "_noise", "_F", "_t", "_baseline")

    def run_state(self) -> dict:
        """Everything the next step depends on (the generator, the channels served, the previous action, the
        step counters, a pool's cursor): with :meth:`load_run_state` a resumed run continues exactly."""
        state = {"rng": self._rng.get_state(), "H": None if self._H is None else list(self._H),
                 "theta": None if self._H is None else list(self._theta),
                 **{name: getattr(self, name, None) for name in self._RUN_TENSORS}}
        if isinstance(self.source, PoolSource):
            state["pool_cursor"] = self.source.cursor
        if self._est is not None or self.csi.nmse > 0:  # imperfect CSI: the error stream and the estimate
            state["csi_rng"] = self._csi_rng.get_state()
            state["csi_estimate"] = None if self._est is None else [list(self._est.H), self._est.g, self._est.w]
        return state

    def load_run_state(self, state: dict) -> None:
        """Restore :meth:`run_state` (tensors moved to this env's device)."""
        self._rng.set_state(state["rng"].cpu())
        move = (lambda t: t if t is None else t.to(self.device))
        self._H = None if state["H"] is None else [move(t) for t in state["H"]]
        self._theta = None if state["theta"] is None else [move(t) for t in state["theta"]]
        for name in self._RUN_TENSORS:
            setattr(self, name, move(state.get(name)))
        if isinstance(self.source, PoolSource) and "pool_cursor" in state:
            self.source.cursor = move(state["pool_cursor"])
        if "csi_rng" in state:
            self._csi_rng.set_state(state["csi_rng"].cpu())
            est = state.get("csi_estimate")
            self._est = None if est is None else dataclasses.replace(
                self.channels(), H=[move(t) for t in est[0]], g=move(est[1]), w=move(est[2]))

    # ---- helpers for tests / apps ------------------------------------------------------------------------
    def _band_phases(self, theta: list[Tensor]) -> list[Tensor]:
        """Per-row phases of per-env ``theta`` (wideband: :func:`ris_thz.system.tie_phases`, a frequency-flat RIS;
        ``scenario.ris_ttd``: true-time-delay elements, :func:`ris_thz.beamforming.wideband.ttd_rows`; S = 1:
        ``theta``)."""
        if self.S == 1:
            return theta
        if self.ris_ttd:
            return ttd_rows(theta, self._meta)
        return [tie_phases(t, self.S) for t in theta]

    def channels(self) -> Channels:
        """The channels currently served (complex, [B]; wideband: the B S rows, ``meta["subcarriers"]`` = S)."""
        return Channels(list(self._H), self._g if self.I else None, self._w, self._noise,
                        meta=dict(self._meta, subcarriers=self.S) if self.S > 1 else {},
                        ris_hardware=self.ris_hardware)

    def estimated_channels(self) -> Channels:
        """What the BS knows of the served channels: the CSI estimate (the observation's), or the channels
        themselves with perfect CSI."""
        return self.channels() if self._est is None else self._est

    def _estimate(self, new: Channels) -> Channels | None:
        """The BS's estimate of freshly drawn channels ``new``: a pool's ``estimates`` of the same indices, else a
        draw of :func:`ris_thz.channel.csi.estimate_channels` from the env's error generator; None = perfect."""
        pool = getattr(self.source, "estimates", None)
        if pool is not None:
            return pool[self.source.last_index].to(self.device, self.cdtype)
        if self.csi.nmse == 0:
            return None
        return estimate_channels(new, self.csi.nmse, self.csi.model, self._csi_rng)[1]
