"""Schema of the Hydra group ``env``: the DRL environment of paper Section IV.B (state, action, reward).

Defaults live in ``conf/env/default.yaml``; every field is checked against the scenario when the environment
is built (:func:`ris_thz.envs.validate_env_config`), and an impossible combination raises a ``ValueError``
that names the offending keys (``env.init``, ``users``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from ..schema import SEED_MAX, rng

ACTION_MODES = ("full", "phases")
PHASES_PRECODERS = ("zf_wf", "zf", "rzf", "mrt", "wmmse", "method1", "method2")  # and wmmse<T> (T unrolled steps)
INITS = ("random", "method1", "method2")
CHANNEL_PROCESSES = ("static", "gauss_markov")
NORMALIZATIONS = ("observation_norm", "vecnorm", "none")
OBSERVATIONS = ("full", "cascaded")
LAYOUTS = ("blocks", "interleaved")
DTYPES = ("float32", "float64")
REWARD_BASELINES = ("none", "theta_one")
WIDEBAND_OBSERVATIONS = ("center", "edges", "all")  # scenario.subcarriers > 1 only


@dataclass
class EnvConfig:
    """One DRL environment (batched over ``num_envs`` channel realisations).

    Attributes:
        episode_steps: T, steps per episode (paper Table I: 20000; truncated at T, never terminated).
        action_mode: ``full`` -- the agent outputs F and every Phi_i, D_a = 2MK + 2 sum_i N_i (IV.B.2);
            ``phases`` -- the agent outputs the Phi_i only (D_a = 2 sum_i N_i) and F is the closed-form
            ``phases_precoder`` on the resulting composite channel (a common, easier variant; not the paper's).
            ``auto`` -- left to the agent preset (``agent.env_overrides``), else ``full``; see :func:`resolve_auto`.
        phases_precoder: precoder used in ``phases`` mode: zf_wf (ZF + water-filling, K <= M) | zf (K <= M) |
            rzf | mrt | wmmse | method1 | method2 (the last three through ``ris_thz.beamforming.solve``) |
            wmmse<T> (T unrolled WMMSE steps from RZF, differentiable: the sumrate learner's precoder);
            ``auto`` -- zf_wf when K <= M, else rzf.
        init: initial action a^(0) at reset (IV.C): random | method1 (SVD null space, K <= M) | method2
            (max-min SINR).
        reward_penalty: lambda >= 0 of the beam-direction change penalty (IV.B.3):
            r_t = C(F_t, Phi_t) - lambda * (||F_t - F_{t-1}||_F^2 / P_t + sum_i ||theta_i,t - theta_i,t-1||^2 / N_i)
            (each term is dimensionless and lies in [0, 4]). 0 = the paper's simulations (pure sum rate).
        channel_process: ``static`` -- channels fixed within an episode and redrawn at reset (the paper's
            Algorithm 1); ``gauss_markov`` -- H_t = rho H_{t-1} + sqrt(1 - rho^2) X_t, X_t a fresh draw of the
            scenario at every step (exactly stationary for zero-mean channels, e.g. ``kind=iid``).
        correlation: rho of ``gauss_markov``, in [0, 1].
        observation: ``full`` -- the paper's state (IV.B.1): F^(t-1), Phi_i^(t-1), H_i, g_k and the direct w_k;
            ``cascaded`` -- a compact sufficient statistic: F^(t-1), Phi_i^(t-1), w, the composite channel
            h_eff at Phi^(t-1), and per hop i the user-side L_i [K, N_i] and BS-side R_i [N_i, M] factors with
            h_eff = L_i diag(theta_i) R_i + (terms without theta_i). Size O(sum_i N_i (K + M)) instead of
            O(sum_i N_i N_{i-1}); costs two extra chains of matrix products per step.
        normalization: whitening of the flat observation (IV.A, critic input): ``observation_norm`` --
            per-feature loc/scale estimated once from ``norm_samples`` seeded channels (stored in the
            transform's state_dict and, if ``norm_stats_path`` is set, in that file); ``vecnorm`` -- running
            statistics (VecNormV2, decay ``vecnorm_decay``); ``none``.
        norm_samples: channel draws used to estimate the ObservationNorm statistics.
        norm_seed: seed of those draws; None -> top-level ``seed`` + 7919 (a stream separate from training).
        norm_stats_path: optional .pt file: loaded when it exists, written after estimation otherwise.
        vecnorm_decay: decay of VecNormV2's running moments.
        layout: order of the real features of a complex tensor: ``blocks`` -- [Re(vec z), Im(vec z)]
            (the paper's two input ports) | ``interleaved`` -- [Re z_1, Im z_1, Re z_2, ...] (a free view).
            The same layout is used for the action vector.
        residual: if True the action is a correction of the previous feasible action,
            F_t = Proj_P(F_{t-1} / sqrt(P_t) + residual_scale * A_F), theta_t = Proj_1(theta_{t-1} +
            residual_scale * A_theta); makes "keep the current beam" the zero action.
        residual_scale: alpha of the residual update.
        keep_state: keep the raw structured state (("channels", ...), ("prev_action", ...)) in the
            transformed env's output (needed to recompute rewards offline; doubles replay memory).
        check_actions: raise ValueError on NaN/inf actions (one host sync per step; disable on GPU for speed,
            non-finite entries are then replaced by 0 before the projection).
        fused_features: build ``observation`` with the one-pass :class:`~ris_thz.envs.transforms.FlatObservation`
            (caches the static channel features between resets); False -> the reference stack
            ComplexSplit -> CatTensors -> ObservationNorm (identical values, ~4 extra passes per step).
        dtype: real dtype of specs, actions and observations (the simulator runs in the scenario's complex
            dtype).
        reward_baseline: ``none`` -- r_t = C (the paper); ``theta_one`` -- r_t = C - C_0(channel), C_0 the sum
            rate of theta = 1 with the closed-form precoder (phases_precoder; zf_wf / rzf in full mode),
            computed once per reset. A per-channel baseline does not change the argmax over actions (with
            gamma = 0 the critic then regresses the advantage over theta = 1, a small-range signal); the
            ``sum_rate`` entry, best-action tracking and every reported number stay absolute.
        observe_prev_action: include F^(t-1), Phi_i^(t-1) in the observation (the paper's state). With
            gamma = 0 and ``residual=false`` the reward does not depend on them, so false removes
            2MK + 2 sum N_i irrelevant inputs (a contextual bandit: state = channel only).
        wideband_observation: which subcarriers of a wideband scenario (``subcarriers`` S > 1) the
            state shows: ``center`` -- subcarrier s_c = S // 2 (f_c itself for odd S, the first above it for even
            S), every key keeps its narrowband shape; ``edges`` -- s = 0, s_c, S - 1 (the band edges, where a
            frequency-flat RIS squints, and the centre); ``all`` -- every subcarrier. With more than one observed
            subcarrier the ``("channels", ...)`` and ``("prev_action", "F")`` keys gain a subcarrier axis after
            the batch axis, [B, S_obs, ...] (the flat ``observation`` concatenates it). Ignored for S = 1.
    """

    episode_steps: int = 200
    action_mode: str = "auto"
    phases_precoder: str = "auto"
    init: str = "random"
    reward_penalty: float = field(default=0.0, metadata=rng(lo=0))
    channel_process: str = "static"
    correlation: float = field(default=0.99, metadata=rng(lo=0, hi=1))
    observation: str = "full"
    normalization: str = "observation_norm"
    norm_samples: int = field(default=1024, metadata=rng(lo=1, integer=True))
    norm_seed: Optional[int] = field(default=None, metadata=rng(lo=0, hi=SEED_MAX, integer=True, none=True,
                                                                 hi_text="2**63 - 1"))
    norm_stats_path: Optional[str] = None
    vecnorm_decay: float = field(default=0.999, metadata=rng(lo=0, hi=1, lo_open=True, hi_open=True))
    layout: str = "blocks"
    residual: bool = False
    residual_scale: float = field(default=0.1, metadata=rng(lo=0, lo_open=True))
    keep_state: bool = False
    check_actions: bool = True
    fused_features: bool = True
    dtype: str = "float32"
    reward_baseline: str = "none"
    observe_prev_action: bool = True
    wideband_observation: str = "center"


def resolve_auto(cfg: EnvConfig, *, users: int, antennas: int, preset: dict | None = None) -> EnvConfig:
    """Concrete ``action_mode`` / ``phases_precoder``: an explicit value wins, then the agent preset's
    ``preset`` (its ``env_overrides``), then the defaults (``full``; zf_wf for K <= M, else rzf)."""
    from dataclasses import replace

    from ..beamforming.linear import closed_form_name

    preset = preset or {}
    mode = cfg.action_mode if cfg.action_mode != "auto" else preset.get("action_mode", "auto")
    precoder = cfg.phases_precoder if cfg.phases_precoder != "auto" else preset.get("phases_precoder", "auto")
    if mode == "auto":
        mode = "full"
    if precoder == "auto":
        precoder = closed_form_name(users, antennas)
    return replace(cfg, action_mode=mode, phases_precoder=precoder)
