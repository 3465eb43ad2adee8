"""Top-level Hydra schemas (structured configs registered in the ConfigStore) and the rules that turn a
composed config into the one a run uses.

The YAML files in ``conf/`` compose *into* these dataclasses, so a typo in an override or a value of the
wrong type is rejected at composition time. Short top-level keys (``hop``, ``users``, ...) are the paper's
symbols; the scenario preset interpolates them (``num_hops: ${hop}``), see the notation table in docs/modelling.md.

* :func:`effective_config` -- composed config -> the config a training run uses (stored with its results);
* :func:`structured_config` -- a stored config back under the schemas (checkpoints, resume);
* :func:`agent_env_keys` -- the agent preset -> env key resolution (one place);
* :func:`validate_train_config` / :func:`validate_evaluate_config` -- every numeric field checked for NaN / inf
  and range before anything is written, the message naming the key the user typed (``hop``, not
  ``scenario.num_hops``) and the allowed range; warnings for suspicious but legal values.
"""

from __future__ import annotations

import copy
import hashlib
import logging
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any, Optional

import torch
from omegaconf import II, MISSING, DictConfig, OmegaConf, open_dict

from .agents.config import AGENT_SCHEMAS, NETWORK_SCHEMAS, BudgetConfig
from .channel.config import ScenarioConfig
from .channel.csi import CSI_MODELS, CSIConfig
from .channel.network import check_network_distances
from .envs.config import EnvConfig, resolve_auto
from .rundir import conf_dir

log = logging.getLogger(__name__)

CONF_DIR = str(conf_dir())  # absolute: the apps work from any cwd (rundir.conf_dir: checkout or wheel)


@dataclass
class LoggerConfig:
    """Where metrics go besides metrics.csv (always written)."""

    backend: str = "csv"  # csv | wandb | tensorboard
    project: str = "ris_thz"
    mode: str = "offline"  # wandb only: offline | online | disabled
    log_interval: int = 100  # env steps between logged rows


@dataclass
class PaperKnobs:
    """The paper's symbols as short top-level overrides (``python -m ris_thz.train hop=2 users=32``)."""

    hop: int = 2  # I, number of RIS hops
    users: int = 4  # K
    antennas: int = 8  # M
    ris_elements: int = 64  # N_i
    tx_power_w: float = 10.0  # P_t
    rician_k: float = 1.0  # K_H = K_g = K_w
    distance: float = 10.0  # d in m
    phase_bits: int = 0  # b-bit RIS phases (0 = continuous); scenario.phase_bits
    ris_amplitude: str = "ideal"  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020); scenario.ris_amplitude
    subcarriers: int = 1  # S OFDM subcarriers across the bandwidth (1 = narrowband, the paper); scenario.subcarriers
    ris_ttd: bool = False  # true-time-delay RIS elements (no beam squint; subcarriers > 1); scenario.ris_ttd
    lr: float = 1e-3  # mu_a = mu_c
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N
    csi_nmse: float = 0.0  # CSI error NMSE, linear (0 = perfect CSI); csi.nmse (ris_thz.channel.csi)


def csi_default() -> CSIConfig:
    """The ``csi`` node's default: ``nmse: ${csi_nmse}`` (the short key), model gaussian."""
    return CSIConfig(nmse=II("csi_nmse"))


HELDOUT_NUM_ENVS = 64  # default B when training on fresh channels
USER_ROWS_PER_UPDATE = 256  # the critic-free learner's default batch: ~256 users per update (B = 256 / K, 8..64)


def heldout_num_envs(algorithm: str, users: int) -> int:
    """The default B of a heldout run (``num_envs: null``): 64; the critic-free learner (whose update cost
    grows with K) draws ~256 users per update instead, B = clip(256 // K, 8, 64) (K = 4: 64, K = 32: 8)."""
    if algorithm != "sumrate":
        return HELDOUT_NUM_ENVS
    return max(8, min(HELDOUT_NUM_ENVS, USER_ROWS_PER_UPDATE // max(1, users)))


@dataclass
class TrainConfig(PaperKnobs):
    scenario: ScenarioConfig = MISSING
    env: EnvConfig = MISSING
    agent: Any = MISSING  # one of agents.config.AGENT_SCHEMAS (the preset's defaults pick it)
    network: Any = MISSING  # one of agents.config.NETWORK_SCHEMAS
    budget: BudgetConfig = MISSING
    logger: LoggerConfig = MISSING
    mode: str = "heldout"  # heldout (train on fresh channels, evaluate on unseen ones) | online
    num_envs: Optional[int] = None  # batched environments B; None -> 64 (heldout) / budget.eval_channels (online)
    distance_range: Optional[list[float]] = None  # [lo, hi] m: fresh training channels spread over the cell (heldout)
    users_range: Optional[list[int]] = None  # [lo, hi]: K drawn per update (agent=sumrate network=gnn, heldout)
    eval_schemes: list[str] = field(default_factory=lambda: ["zf_no_ris", "zf_wf", "wmmse", "method2", "align", "ao"])
    objective: str = "ratio"  # returned to a Hydra sweeper: ratio (single action / best classical) | rate | policy_plus_ao
    init: Optional[str] = None  # alias of env.init (random | method1 | method2); None keeps env.init
    resume: Optional[str] = None  # a run dir to continue
    out_dir: Optional[str] = None  # default: Hydra's run dir
    overwrite: bool = False  # true: replace the run in out_dir (default: such a dir is refused)
    csi: CSIConfig = field(default_factory=csi_default)  # what the BS knows: the env observes the estimate


@dataclass
class EvaluateConfig(PaperKnobs):
    scenario: ScenarioConfig = MISSING
    csi: CSIConfig = field(default_factory=csi_default)  # every scheme designs on the estimate, scored on the truth
    schemes: list[str] = II("default_schemes:${scenario.kind}")  # default: the scenario kind's (chain: these; scenario.kind=network: wmmse_no_ris, fixed_chain, route_single, route)
    num_channels: int = 256
    distances: list[float] = field(default_factory=list)  # empty -> [distance]
    solver_options: dict[str, Any] = field(default_factory=dict)  # per scheme: {ao: {max_iters: 500}}
    checkpoint: Optional[str] = None  # a training run dir or checkpoint file, for the `ddpg` scheme
    batch_size: int = 256  # channels solved at once
    out_dir: Optional[str] = None
    overwrite: bool = False  # true: replace the results in out_dir (default: such a dir is refused)


CHAIN_SCHEMES = ("zf_no_ris", "zf_wf", "method2", "ao", "rcg")  # evaluate's default schemes on a RIS chain


def default_schemes(kind: str) -> list[str]:
    """Evaluate's ``schemes`` unless given: the network solvers for ``scenario.kind=network``
    (:data:`ris_thz.beamforming.routing.NETWORK_DEFAULT_SCHEMES`; the chain solvers are refused there), else
    :data:`CHAIN_SCHEMES`."""
    if kind == "network":
        from .beamforming.routing import NETWORK_DEFAULT_SCHEMES

        return list(NETWORK_DEFAULT_SCHEMES)
    return list(CHAIN_SCHEMES)


def resolve_device(device: str) -> torch.device:
    """``cpu``, ``cuda`` or ``cuda:N`` as a torch.device; a ValueError naming ``device`` otherwise."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device: expected 'cpu', 'cuda' or 'cuda:N', got {device!r}") from None
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device: expected 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device: {device!r} requested but CUDA is not available (use device=cpu)")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ValueError(f"device: {device!r} requested but only {torch.cuda.device_count()} GPU(s) exist")
    return dev


MODES = ("heldout", "online")
# The train app's return value, for Hydra sweepers (ris_thz.evaluation.summary.objective_value): the held-out
# single action / the best classical scheme of the run, its mean sum rate, or that action refined by AO / the
# best classical scheme.
OBJECTIVES = ("ratio", "rate", "policy_plus_ao")
AGENT_ENV_KEYS = ("action_mode", "phases_precoder")  # what an agent preset may choose for the env


def agent_env_keys(cfg: DictConfig) -> dict[str, str]:
    """Concrete ``env.action_mode`` / ``env.phases_precoder``: an explicit ``env.<key>`` wins over the agent
    preset's ``agent.env_overrides``, which wins over ``auto`` (full; zf_wf for K <= M, else rzf)."""
    preset = dict(cfg.agent.env_overrides or {})
    unknown = [key for key in preset if key not in AGENT_ENV_KEYS]
    if unknown:
        raise ValueError(f"agent.env_overrides: only {list(AGENT_ENV_KEYS)} can be set by an agent preset, "
                         f"got {unknown}")
    env = resolve_auto(EnvConfig(**{k: cfg.env[k] for k in AGENT_ENV_KEYS}), users=int(cfg.scenario.users),
                       antennas=int(cfg.scenario.antennas), preset=preset)
    return {key: getattr(env, key) for key in AGENT_ENV_KEYS}


RUN_DIR_NAME_MAX = 160  # characters of the overrides in a run dir's name (file systems allow 255 per name)


def run_dir_suffix(text: str, sep: str = "_") -> str:
    """``_<overrides>`` for Hydra's run dir name ('' without overrides); a long override list is cut to
    ``RUN_DIR_NAME_MAX`` characters plus a hash of the whole list, so the name stays unique and legal."""
    if not text:
        return ""
    if len(text) > RUN_DIR_NAME_MAX:
        text = f"{text[:RUN_DIR_NAME_MAX - 9]}~{hashlib.sha1(text.encode()).hexdigest()[:8]}"
    return f"{sep}{text}"


POLISH_SOLVERS = ("ao", "rcg")  # iterative solvers that accept the policy's phases as their start


def effective_config(cfg: DictConfig) -> DictConfig:
    """The config a training run actually uses (stored in config.yaml and in checkpoints).

    * ``init`` (top level, optional) -> ``env.init``;
    * :func:`agent_env_keys` -> ``env.action_mode`` / ``env.phases_precoder``;
    * ``budget.episode_steps`` -> ``env.episode_steps`` (T);
    * ``network=gnn`` -> ``env.keep_state=true`` (the GNN reads the raw channels);
    * ``mode=online`` -> ``num_envs = budget.eval_channels`` (env b serves channel b); heldout default 64.
    """
    validate_train_config(cfg)  # on the composed config: messages name the keys the user typed
    cfg = copy.deepcopy(cfg)
    OmegaConf.resolve(cfg)  # concrete values: sub-nodes (scenario, env) travel alone into builders
    if cfg.mode not in MODES:
        raise ValueError(f"mode: expected one of {list(MODES)}, got {cfg.mode!r}")
    if cfg.agent.algorithm not in AGENT_SCHEMAS:
        raise ValueError(f"agent.algorithm: expected one of {sorted(AGENT_SCHEMAS)}, got {cfg.agent.algorithm!r}")
    with open_dict(cfg):
        if cfg.get("init") is not None:
            cfg.env.init = cfg.init
        for key, value in agent_env_keys(cfg).items():
            cfg.env[key] = value
        cfg.env.episode_steps = int(cfg.budget.episode_steps)
        if cfg.network.kind == "gnn":  # the GNN reads the raw channels, which the env then keeps
            cfg.env.keep_state = True
        if cfg.mode == "online":
            if cfg.num_envs is not None and int(cfg.num_envs) != int(cfg.budget.eval_channels):
                log.warning("mode=online: num_envs=%s replaced by budget.eval_channels=%s (env b serves "
                            "evaluation channel b)", cfg.num_envs, cfg.budget.eval_channels)
            cfg.num_envs = int(cfg.budget.eval_channels)
        elif cfg.num_envs is None:
            cfg.num_envs = heldout_num_envs(str(cfg.agent.algorithm), int(cfg.scenario.users))
    # ranges were checked by validate_train_config (budget, num_envs, logger); what needs the resolved config:
    if cfg.budget.eval_polish_solver not in POLISH_SOLVERS:
        raise ValueError(f"budget.eval_polish_solver: expected one of {list(POLISH_SOLVERS)}, "
                         f"got {cfg.budget.eval_polish_solver!r}")
    _check_effective_env(cfg)
    check_replay_memory(cfg)
    return cfg


def _check_effective_env(cfg: DictConfig) -> None:
    """The env's own combination rules (:func:`ris_thz.envs.validate_env_config`) on the effective env config,
    here rather than when the env is built (after the run dir exists)."""
    from .envs import validate_env_config

    sc = cfg.scenario
    validate_env_config(OmegaConf.to_object(cfg.env), antennas=int(sc.antennas), users=int(sc.users),
                        num_hops=int(sc.num_hops), can_sample=cfg.mode != "online")


# ---- validation: before anything is written ----------------------------------------------------------------
SEED_MAX = 2**63 - 1  # torch generators take any 64-bit seed; derived seeds add offsets to it
_INTERPOLATION = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")
_ABSENT = object()
# scenario floats that may be +inf: pure line of sight (rician_k_* = .inf) and a fully blocked direct link
_SCENARIO_INF_OK = {"rician_k_h", "rician_k_g", "rician_k_w", "direct_blockage_db"}


def short_key(cfg: DictConfig, path: str) -> str:
    """The key a user types for the dotted ``path``: plain interpolations are followed to their source
    (``scenario.num_hops: ${hop}`` -> ``hop``, ``agent.actor_lr: ${lr}`` -> ``lr``)."""
    seen = {path}
    while True:
        parent_path, _, leaf = path.rpartition(".")
        try:
            parent = OmegaConf.select(cfg, parent_path) if parent_path else cfg
            node = parent._get_node(leaf) if isinstance(parent, DictConfig) else None
            raw = node._value() if node is not None else None
        except Exception:  # noqa: BLE001  (an unresolvable parent: keep the path as given)
            return path
        match = _INTERPOLATION.match(raw) if isinstance(raw, str) else None
        if match is None or match.group(1) in seen:
            return path
        path = match.group(1)
        seen.add(path)


def _describe(*, lo, hi, lo_open, hi_open, integer, none, inf, note) -> str:
    kind = "an integer" if integer else ("a number" if inf else "a finite number")
    if lo is not None and hi is not None:
        text = f"{kind} in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    elif lo is not None:
        text = f"{kind} {'>' if lo_open else '>='} {lo}"
    elif hi is not None:
        text = f"{kind} {'<' if hi_open else '<='} {hi}"
    else:
        text = kind
    if note:
        text += f" ({note})"
    elif inf and not integer:
        text += " (inf allowed)"
    return f"null or {text}" if none else text


class _Checks:
    """Range checks on a composed config: values from its resolved container, messages naming
    :func:`short_key` of each path."""

    def __init__(self, cfg: DictConfig):
        self.cfg = cfg
        try:
            self.data = OmegaConf.to_container(cfg, resolve=True)
        except Exception as err:  # an interpolation that does not resolve (e.g. hop=${nope})
            from omegaconf.errors import OmegaConfBaseException

            if isinstance(err, OmegaConfBaseException):
                raise ValueError(f"{err.full_key or 'config'}: {str(err.msg).splitlines()[0]}") from None
            raise

    def value(self, path: str):
        node: Any = self.data
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                return _ABSENT
            node = node[part]
        return node

    def key(self, path: str) -> str:
        return short_key(self.cfg, path)

    def fail(self, path: str, requirement: str, value) -> None:
        raise ValueError(f"{self.key(path)}: must be {requirement}, got {value!r}")

    def number(self, path: str, *, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False,
               integer: bool = False, none: bool = False, inf: bool = False, note: str = "",
               hi_text: str | None = None):
        """The value at ``path`` (None / absent passed through), or a ValueError naming the key and the range."""
        value = self.value(path)
        if value is _ABSENT:
            return None
        requirement = _describe(lo=lo, hi=hi_text or hi, lo_open=lo_open, hi_open=hi_open, integer=integer,
                                none=none, inf=inf, note=note)
        if value is None:
            if none:
                return None
            self.fail(path, requirement, value)
        numeric = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not numeric:
            self.fail(path, requirement, value)
        if isinstance(value, float) and (math.isnan(value) or (math.isinf(value) and not (inf and value > 0))):
            self.fail(path, requirement, value)
        if lo is not None and (value <= lo if lo_open else value < lo):
            self.fail(path, requirement, value)
        if hi is not None and (value >= hi if hi_open else value > hi):
            self.fail(path, requirement, value)
        return value

    def integers(self, path: str, *, lo: int, min_len: int = 1):
        """A list of integers >= ``lo`` with at least ``min_len`` entries (network widths)."""
        value = self.value(path)
        if value is _ABSENT:
            return None
        ok = isinstance(value, list) and len(value) >= min_len and all(
            isinstance(v, int) and not isinstance(v, bool) and v >= lo for v in value)
        if not ok:
            self.fail(path, f"a list of at least {min_len} integer(s) >= {lo}", value)
        return value

    def seed(self, path: str, *, none: bool = False):
        return self.number(path, lo=0, hi=SEED_MAX, integer=True, none=none, hi_text="2**63 - 1")

    def warn(self, path: str, message: str) -> None:
        log.warning("%s: %s", self.key(path), message)


def _check_knobs(c: _Checks, *, train: bool) -> None:
    """The paper's short top-level keys (PaperKnobs)."""
    c.number("hop", lo=0, integer=True)
    for name in ("users", "antennas", "ris_elements"):
        c.number(name, lo=1, integer=True)
    c.number("tx_power_w", lo=0, lo_open=True)
    _check_physical(c, "tx_power_w", hi=TX_POWER_MAX_W, requirement=TX_POWER_TEXT)
    c.number("rician_k", lo=0, inf=True)
    c.number("distance", lo=0, lo_open=True)
    c.number("subcarriers", lo=1, integer=True)
    _check_ris_hardware_knobs(c)
    lr = c.number("lr", lo=0, lo_open=True)
    if train and lr is not None and lr > 1:
        c.warn("lr", f"{lr:g} > 1 is an unusually large learning rate (training will likely diverge)")
    c.seed("seed")
    _check_csi(c)
    if train:
        _check_norm_stats_path(c)


def _check_norm_stats_path(c: _Checks) -> None:
    """``env.norm_stats_path``: a .pt file, new ones only in an existing directory (no directory is ever made
    for it), refused here before the run dir exists (:func:`ris_thz.envs.transforms.norm_stats_path_problem`)."""
    from .envs.transforms import norm_stats_path_problem

    path = c.value("env.norm_stats_path")
    problem = norm_stats_path_problem(path) if isinstance(path, str) else None
    if problem:
        raise ValueError(f"env.norm_stats_path: {problem}, got {path!r}")


WIDEBAND_SOLVER_OPTIONS = {  # evaluate's solver_options per wideband scheme (ris_thz.evaluation.wideband)
    "wb_center": ("precoder", "wmmse_iters"), "wb_ttd": ("wmmse_iters",),
    "wb_wideband": ("precoder", "wideband_iters", "wmmse_iters", "extra_starts"), "random": ("tries", "precoder"),
}


def _wideband_subcarriers(c: _Checks) -> int:
    """S of the composed config (``scenario.subcarriers``, else the short key), 1 when absent."""
    for path in ("scenario.subcarriers", "subcarriers"):
        value = c.value(path)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    return 1


def _check_wideband_apps(c: _Checks, *, train: bool, policy_schemes: tuple[str, ...] = ()) -> bool:
    """What train / evaluate support with wideband channels (``subcarriers`` S > 1); returns whether
    the config is wideband. Train: an agent in ``env.action_mode=phases`` (``agent=sumrate`` with any network,
    ``agent=ddpg`` / ``td3``) on the wideband env (:class:`ris_thz.envs.RISEnv`: random init, full observation,
    no residual, perfect CSI), evaluated beside the wideband schemes. Evaluate: the schemes of
    :data:`ris_thz.beamforming.wideband.WIDEBAND_SCHEMES` and the trained policy, perfect CSI. Anything else is
    refused with one line naming the key and the allowed values."""
    from .beamforming.wideband import WIDEBAND_SCHEMES

    S = _wideband_subcarriers(c)
    if S <= 1:
        return False
    key = "subcarriers" if c.value("subcarriers") == S else c.key("scenario.subcarriers")
    if c.value("scenario.kind") == "iid":
        raise ValueError(f"{key}: subcarriers > 1 needs a geometric scenario (scenario.kind=geometric), got "
                         "scenario.kind='iid'")
    nmse = c.value("csi.nmse")
    if isinstance(nmse, (int, float)) and nmse > 0:
        raise ValueError(f"{c.key('csi.nmse')}: with {key}={S} (wideband) only perfect CSI (0) is supported, "
                         f"got {nmse!r}")
    allowed = list(WIDEBAND_SCHEMES) + list(policy_schemes)
    path = "eval_schemes" if train else "schemes"
    schemes = c.value(path)
    bad = [x for x in (schemes if isinstance(schemes, list) else []) if x not in allowed]
    if bad and not train:
        raise ValueError(f"{path}: {bad} have no wideband meaning with {key}={S}; use a subset of {allowed}")
    if not train:
        for scheme, options in (c.value("solver_options") or {}).items():
            accepted = WIDEBAND_SOLVER_OPTIONS.get(scheme)
            if scheme == "ao":  # the centre AO of the designs
                from .beamforming.base import solver_options as options_of

                accepted = tuple(options_of("ao"))
            if accepted is None:
                raise ValueError(f"solver_options.{scheme}: no options with {key}={S}; accepted: "
                                 f"{sorted(WIDEBAND_SOLVER_OPTIONS) + ['ao']}")
            unknown = sorted(set(options or {}) - set(accepted))
            if unknown:
                raise ValueError(f"solver_options.{scheme}: unknown option(s) {unknown}; accepted: {sorted(accepted)}")
        return True
    env_keys = agent_env_keys(c.cfg)
    if env_keys["action_mode"] != "phases":
        raise ValueError(f"env.action_mode: with {key}={S} (wideband) only env.action_mode=phases is supported "
                         f"(e.g. agent=sumrate or agent=ddpg), got {env_keys['action_mode']!r}")
    init = c.value("init")
    init = c.value("env.init") if init in (None, _ABSENT) else init
    for env_key, value, ok in (("env.init", init, "random"), ("env.observation", c.value("env.observation"), "full"),
                               ("env.residual", c.value("env.residual"), False)):
        if value is not _ABSENT and value != ok:
            raise ValueError(f"{env_key}: with {key}={S} (wideband) only {env_key}={str(ok).lower()} is supported, "
                             f"got {value!r}")
    if bad:  # the held-out summary skips them (summary.json's skipped_schemes says why)
        c.warn(path, f"{bad} have no wideband meaning with {key}={S} and are skipped; wideband schemes: {allowed}")
    return True


def _check_csi(c: _Checks) -> None:
    """``csi_nmse`` (``csi.nmse``: a finite number in [0, 100], linear) and ``csi.model`` (gaussian | cascaded)."""
    c.number("csi.nmse", lo=0, hi=CSI_NMSE_MAX, note="linear NMSE, 0 = perfect CSI; 100 = +20 dB, an estimate that "
             "is all error")
    model = c.value("csi.model")
    if model is not _ABSENT and model not in CSI_MODELS:
        raise ValueError(f"csi.model: expected one of {list(CSI_MODELS)}, got {model!r}")


def _check_ris_hardware_knobs(c: _Checks) -> None:
    """``phase_bits`` (integer 0..8) and ``ris_amplitude`` (ideal | practical)."""
    from .channel.ris_hardware import AMPLITUDES, MAX_PHASE_BITS

    c.number("phase_bits", lo=0, hi=MAX_PHASE_BITS, integer=True, note="0 = continuous phase")
    amp = c.value("ris_amplitude")
    if amp is not _ABSENT and amp not in AMPLITUDES:
        raise ValueError(f"ris_amplitude: expected one of {list(AMPLITUDES)}, got {amp!r}")


# Physical ranges: a value outside them is refused before anything runs, naming the key (it was blamed
# on training -- "training diverged at step 1" -- or on a solver's numerical breakdown).
# P_t: 1 MW (90 dBm) is generous -- a THz transmitter delivers mW to W, a macro-cell BS ~100 W -- and keeps
# P_t |h|^2 / sigma^2 far inside float32 (tx_power_w=1e308 is inf in the float32 env and every reward NaN).
TX_POWER_MAX_W = 1e6
TX_POWER_TEXT = "a finite number <= 1e6 (W; 1e6 W = 90 dBm, a THz transmitter gives mW to W)"
# CSI error NMSE, linear: 100 = +20 dB, an error 100 times the channel's power; beyond that the estimate carries
# no information (and csi_nmse=1e300 overflows the float32 estimate).
CSI_NMSE_MAX = 100
# The carrier: 1 GHz .. 10 THz. Below 1 GHz a wavelength exceeds 30 cm, so a 2-lambda-spaced RIS spans metres and
# the near-field geometry (arrays small against the link) breaks down; above 10 THz is the infrared (no
# absorption model). The absorption models narrow it further (kokkoniemi: 100-450 GHz, itu_p676: 1-1000 GHz)
# unless scenario.absorption.allow_extrapolation=true.
FREQUENCY_RANGE_HZ = (1e9, 1e13)
FREQUENCY_TEXT = "a finite number in [1e9, 1e13] (Hz, 1 GHz .. 10 THz)"
# Receiver noise figure, dB: real THz receivers have 5-20 dB; +-100 dB (10 orders of magnitude of noise power
# either way) is a sanity range -- below 0 dB is warned about, beyond it the noise power leaves any meaning.
NOISE_FIGURE_RANGE_DB = (-100, 100)
# The shortest BS -> user-cluster distance d (``distance`` / evaluate's ``distances``, m) the geometry supports
# (ris_thz.channel.geometry): the BS sits at the origin facing +x, the users are uniform in a disk of radius
# scenario.user_spread_m around (d, 0, 0), so d >= user_spread_m keeps every user in front of the BS (x > 0; the
# draws' radius is < user_spread_m); the RISs sit ris_offset_m off the BS-user line (chain) or ends_offset_m
# behind the BS and the user centre (ends), whatever d is. And never below 0.1 m: the per-element Friis model with
# exact (spherical) distances needs every link many wavelengths long and longer than the arrays (0.1 m = 40
# lambda at 120 GHz; an 8 x 16 RIS at 2 lambda spans 8 cm). The paper's figures use d = 1 .. 20 m.
MIN_DISTANCE_M = 0.1


def _check_physical(c: _Checks, path: str, *, lo: float | None = None, hi: float | None = None,
                    requirement: str) -> None:
    """A finite number at ``path`` outside [lo, hi] refused (``requirement`` says the range); values that are
    not finite numbers are left to the checks that name them (:meth:`_Checks.number`)."""
    value = c.value(path)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        c.fail(path, requirement, value)


def min_distance_m(c: _Checks) -> tuple[float, str]:
    """(the shortest ``distance`` the geometry supports, m; why) for the composed scenario: see MIN_DISTANCE_M."""
    spread = c.value("scenario.user_spread_m")
    spread = float(spread) if isinstance(spread, (int, float)) and not isinstance(spread, bool) else 0.0
    if math.isfinite(spread) and spread > MIN_DISTANCE_M:
        return spread, (f"m; the users' disk, radius {c.key('scenario.user_spread_m')}={spread:g} m, must lie in "
                        "front of the BS")
    return MIN_DISTANCE_M, "m; the per-element near-field model needs links of many wavelengths"


def _check_distance_minimum(c: _Checks, path: str) -> None:
    """``scenario.distance_m`` (the ``distance`` knob) >= :func:`min_distance_m`; geometric scenarios only."""
    value = c.value(path)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return  # the finiteness checks name it
    lo, why = min_distance_m(c)
    if value < lo:
        c.fail(path, f"a finite number >= {lo:g} ({why})", value)


def _check_scenario(c: _Checks) -> None:
    """NaN / inf in every float of the scenario, the ranges the channel model does not check itself, then
    :func:`ris_thz.channel.validate_scenario` (its field names mapped to the keys the user typed)."""
    import dataclasses

    from .channel.config import AbsorptionConfig

    def floats(schema, prefix):
        for f in dataclasses.fields(schema):  # annotations as strings (PEP 563) or as types
            if "float" in (f.type if isinstance(f.type, str) else repr(f.type)):
                yield f"{prefix}{f.name}", f.name

    for path, name in [*floats(ScenarioConfig, "scenario."), *floats(AbsorptionConfig, "scenario.absorption.")]:
        c.number(path, inf=name in _SCENARIO_INF_OK)
    c.number("scenario.ris_rows", lo=1, integer=True, none=True)
    c.seed("scenario.layout_seed")
    kind = c.value("scenario.kind")
    if kind != "iid":
        c.number("scenario.absorption.temperature_k", lo=0, lo_open=True)
        c.number("scenario.absorption.relative_humidity", lo=0, hi=100)
        c.number("scenario.absorption.pressure_hpa", lo=0, lo_open=True)
        _check_physical(c, "scenario.tx_power_w", hi=TX_POWER_MAX_W, requirement=TX_POWER_TEXT)
        if isinstance(c.value("scenario.frequency_hz"), (int, float)) and c.value("scenario.frequency_hz") > 0:
            _check_physical(c, "scenario.frequency_hz", lo=FREQUENCY_RANGE_HZ[0], hi=FREQUENCY_RANGE_HZ[1],
                            requirement=FREQUENCY_TEXT)  # <= 0: validate_scenario's "must be > 0"
        lo, hi = NOISE_FIGURE_RANGE_DB
        c.number("scenario.noise_figure_db", lo=lo, hi=hi, note="dB; real receivers have 5-20 dB")
        _check_distance_minimum(c, "scenario.distance_m")
        if c.value("scenario.user_layout") == "cell":  # every user on its own at x >= cell_min_m
            _check_physical(c, "scenario.cell_min_m", lo=MIN_DISTANCE_M,
                            requirement=f"a finite number >= {MIN_DISTANCE_M:g} (m; the per-element near-field model "
                                        "needs links of many wavelengths)")
        nf = c.value("scenario.noise_figure_db")
        if isinstance(nf, (int, float)) and nf < 0:
            c.warn("scenario.noise_figure_db", f"{nf:g} dB < 0 dB is a receiver better than noiseless "
                                               f"(the SNR rises by {-nf:g} dB)")
    from .channel import validate_scenario

    try:
        validate_scenario(c.cfg.scenario)
    except ValueError as err:
        text = str(err)
        field_name, sep, rest = text.partition(": ")
        if sep and re.fullmatch(r"[A-Za-z_][\w.]*", field_name):
            raise ValueError(f"{c.key('scenario.' + field_name)}: {rest}") from None
        raise


def _check_schemes(c: _Checks, path: str, *, extra: tuple[str, ...] = ()) -> list[str]:
    from .beamforming.base import available_solvers

    schemes = c.value(path)
    if schemes is _ABSENT or schemes is None:
        return []
    known = set(available_solvers()) | set(extra)
    unknown = [s for s in schemes if s not in known]
    if unknown:
        raise ValueError(f"{path}: unknown scheme(s) {unknown}; known: {', '.join(sorted(known))}")
    return list(schemes)


def validate_train_config(cfg: DictConfig) -> None:
    """Every numeric field of a composed training config checked for NaN / inf and range (ValueError naming the
    key the user typed and the allowed range), warnings for suspicious but legal values. Called by
    :func:`effective_config`, so before a run writes anything."""
    c = _Checks(cfg)
    _check_knobs(c, train=True)
    _check_scenario(c)
    c.number("num_envs", lo=1, integer=True, none=True)
    check_network_distances(cfg.scenario, "distance_range", cfg.get("distance_range"))
    _check_distance_range(c)
    _check_users_range(c)
    for name in ("episodes", "episode_steps", "eval_channels", "eval_refine_steps", "checkpoint_interval"):
        c.number(f"budget.{name}", lo=1, integer=True)
    c.number("budget.eval_polish_iters", lo=0, integer=True)
    c.number("budget.init_random_frames", lo=0, integer=True)
    c.number("budget.eval_seed_offset", lo=0, hi=2**62, integer=True, hi_text="2**62")
    c.number("budget.max_seconds", lo=0, none=True, inf=True, note="0 = no cap")
    c.number("budget.checkpoint_replay_max_gib", lo=0, inf=True, note="0 = never save the replay buffer")
    c.number("budget.num_threads", lo=0, integer=True)
    c.number("logger.log_interval", lo=1, integer=True)
    # env
    c.number("env.reward_penalty", lo=0)
    c.number("env.correlation", lo=0, hi=1)
    c.number("env.norm_samples", lo=1, integer=True)
    c.seed("env.norm_seed", none=True)
    c.number("env.vecnorm_decay", lo=0, hi=1, lo_open=True, hi_open=True)
    c.number("env.residual_scale", lo=0, lo_open=True)
    _check_agent(c)
    _check_network(c)
    if not _check_wideband_apps(c, train=True):
        _check_schemes(c, "eval_schemes")
    objective = c.value("objective")
    if objective is not _ABSENT and objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {objective!r}")


def check_objective(cfg: DictConfig) -> str:
    """The train app's ``objective``, refused up front (one line naming the key) when the run's summary will not
    hold it: a ratio needs a classical scheme in ``eval_schemes``, ``policy_plus_ao`` the summary's AO refinement
    of the single action. The app's check, not :func:`validate_train_config`'s: library runs (the figures'
    ``eval_schemes=[]``) return no objective."""
    c = _Checks(cfg)
    value = c.value("objective")
    value = "ratio" if value is _ABSENT else value  # a checkpoint's config from before the key
    if value not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {value!r}")
    if value in ("ratio", "policy_plus_ao") and not c.value("eval_schemes"):
        raise ValueError(f"objective: {value} is a ratio to the best classical scheme of eval_schemes, which is "
                         "empty; list one (e.g. eval_schemes=[ao]) or use objective=rate")
    if value == "policy_plus_ao":
        iters, solver = c.value("budget.eval_polish_iters"), c.value("budget.eval_polish_solver")
        hops, wideband = c.value("scenario.num_hops"), _wideband_subcarriers(c) > 1
        if wideband or not iters or solver != "ao" or not hops:
            raise ValueError("objective: policy_plus_ao needs the AO refinement of the policy's action in the "
                             "summary: budget.eval_polish_iters > 0, budget.eval_polish_solver=ao, hop >= 1 and "
                             f"subcarriers=1; got budget.eval_polish_iters={iters!r}, "
                             f"budget.eval_polish_solver={solver!r}, hop={hops!r}"
                             + (" with wideband subcarriers" if wideband else ""))
    return str(value)


def _check_distance_range(c: _Checks) -> None:
    """``distance_range``: null or [lo, hi] with 0 < lo <= hi finite (m); heldout training only."""
    value = c.value("distance_range")
    if value is _ABSENT or value is None:
        return
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
          and 0 < value[0] <= value[1])
    if not ok:
        c.fail("distance_range", "null or [lo, hi] with 0 < lo <= hi finite numbers (m)", value)
    lo, why = min_distance_m(c)
    if c.value("scenario.kind") != "iid" and value[0] < lo:
        c.fail("distance_range", f"null or [lo, hi] with lo >= {lo:g} ({why})", value)
    if c.value("mode") == "online":
        c.fail("distance_range", "null with mode=online (the pool is fixed at `distance`)", value)


def _check_users_range(c: _Checks) -> None:
    """``users_range``: null or [lo, hi] integers, 1 <= lo <= hi; the equivariant GNN learner, heldout only."""
    value = c.value("users_range")
    if value is _ABSENT or value is None:
        return
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, int) and not isinstance(v, bool) for v in value) and 1 <= value[0] <= value[1])
    if not ok:
        c.fail("users_range", "null or [lo, hi] with integers 1 <= lo <= hi", value)
    gnn = c.value("network.kind") == "gnn" and c.value("network.arch") in ("gnn", _ABSENT)
    if c.value("agent.algorithm") != "sumrate" or not gnn or c.value("mode") == "online":
        c.fail("users_range", "null unless agent=sumrate network=gnn mode=heldout (the one policy that runs at any "
               "K)", value)


def _check_agent(c: _Checks) -> None:
    algorithm = c.value("agent.algorithm")
    prec = c.value("agent.eval_precoder")
    if prec not in (_ABSENT, None):
        from .beamforming.wmmse import unrolled_iterations
        from .envs.config import PHASES_PRECODERS

        if prec not in PHASES_PRECODERS and unrolled_iterations(str(prec)) is None:
            c.fail("agent.eval_precoder", f"null or one of {list(PHASES_PRECODERS)} or wmmse<T> (T unrolled WMMSE "
                   "steps, e.g. wmmse10)", prec)
    for name in ("actor_lr", "critic_lr", "lr"):  # ddpg / td3: actor_lr, critic_lr; sumrate: lr
        value = c.number(f"agent.{name}", lo=0, lo_open=True)
        if value is not None and value > 1 and c.key(f"agent.{name}") != "lr":  # `lr` warned above
            c.warn(f"agent.{name}", f"{value:g} > 1 is an unusually large learning rate")
    c.number("agent.min_lr", lo=0)
    c.number("agent.grad_clip", lo=0, note="0 = off")
    mode = c.value("agent.lr_decay_mode")
    if algorithm in ("ddpg", "td3") and mode != "inverse_time":
        c.number("agent.lr_decay", lo=0, hi=1, hi_open=True)
    else:
        c.number("agent.lr_decay", lo=0)
    c.number("agent.gamma", lo=0, hi=1)
    c.number("agent.tau", lo=0, hi=1, lo_open=True)
    c.number("agent.buffer_size", lo=1, integer=True)
    batch = c.number("agent.batch_size", lo=1, integer=True)
    buffer = c.value("agent.buffer_size")
    if isinstance(batch, int) and isinstance(buffer, int) and batch > buffer:
        raise ValueError(f"agent.batch_size: must be <= agent.buffer_size={buffer}, got {batch}")
    c.number("agent.target_update_interval", lo=1, integer=True)
    c.number("agent.updates_per_batch", lo=0, integer=True)
    c.number("agent.exploration_sigma_init", lo=0)
    c.number("agent.exploration_sigma_end", lo=0)
    c.number("agent.exploration_annealing_frames", lo=1, integer=True)
    c.number("agent.reward_scale", lo=0, lo_open=True)
    c.number("agent.eval_noise_sigma", lo=0)
    c.number("agent.num_qvalue_nets", lo=1, integer=True)
    c.number("agent.policy_noise", lo=0)
    c.number("agent.noise_clip", lo=0)
    c.number("agent.policy_delay", lo=1, integer=True)
    _check_compile(c)


def _check_compile(c: _Checks) -> None:
    """``agent.compile`` (a bool; DDPG's update only) and ``agent.compile_mode`` (null or a torch.compile mode)."""
    from .agents.ddpg import COMPILE_MODES

    value = c.value("agent.compile")
    if value is not _ABSENT:
        if not isinstance(value, bool):
            c.fail("agent.compile", "true or false", value)
        if value and c.value("agent.algorithm") != "ddpg":
            c.fail("agent.compile", f"false with agent.algorithm={c.value('agent.algorithm')} (the compiled update "
                   "is DDPG's)", value)
    mode = c.value("agent.compile_mode")
    if mode is not _ABSENT and mode not in COMPILE_MODES:
        c.fail("agent.compile_mode", f"null or one of {[m for m in COMPILE_MODES if m]}", mode)


def _check_network(c: _Checks) -> None:
    if c.value("network.kind") == "gnn":
        c.number("network.hidden", lo=1, integer=True)
        c.number("network.layers", lo=1, integer=True)
        c.number("network.refine_steps", lo=0, integer=True)
        c.number("network.user_chains", lo=0, integer=True)
        c.number("network.rate_steps", lo=0, integer=True)
        c.number("network.select_chains", lo=1, integer=True)
        chains = c.value("network.user_chains")
        if c.value("network.select_best") is True and isinstance(chains, int) and chains == 0:
            c.fail("network.select_best", "false with network.user_chains=0 (it compares the network's phases "
                   "with the users' chains)", True)
        return
    c.integers("network.actor_hidden", lo=1)
    c.integers("network.critic_hidden", lo=1, min_len=2)
    layer = c.value("network.critic_action_layer")
    if layer is not _ABSENT and (isinstance(layer, bool) or layer not in (0, 1)):
        c.fail("network.critic_action_layer", "0 (input) or 1 (second hidden layer)", layer)


def validate_evaluate_config(cfg: DictConfig, policy_schemes: tuple[str, ...] = ()) -> None:
    """The evaluate app's config: sizes, seed, channel counts, distances, scenario, scheme names and solver
    options (ValueError naming the key), before anything is written."""
    from .beamforming.base import solver_options as options_of

    c = _Checks(cfg)
    _check_knobs(c, train=False)
    _check_scenario(c)
    c.number("num_channels", lo=1, integer=True)
    c.number("batch_size", lo=1, integer=True)
    distances = c.value("distances")
    for d in distances if isinstance(distances, list) else []:
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise ValueError(f"distances: every distance must be a finite number > 0 (m), got {d!r}")
    check_network_distances(cfg.scenario, "distances", distances)
    if c.value("scenario.kind") != "iid":
        lo, why = min_distance_m(c)
        for d in distances if isinstance(distances, list) else []:
            if d < lo:
                raise ValueError(f"distances: every distance must be a finite number >= {lo:g} ({why}), got {d!r}")
    if _check_wideband_apps(c, train=False, policy_schemes=policy_schemes):
        if not c.value("schemes"):
            raise ValueError("schemes: give at least one scheme, e.g. schemes=[zf_wf,wb_center]")
        return
    schemes = _check_schemes(c, "schemes", extra=policy_schemes)
    if not schemes:
        raise ValueError("schemes: give at least one scheme, e.g. schemes=[zf_no_ris,ao]")
    for scheme, options in (c.value("solver_options") or {}).items():
        if scheme not in schemes:
            raise ValueError(f"solver_options.{scheme}: {scheme!r} is not in schemes={schemes}")
        if scheme in policy_schemes:
            raise ValueError(f"solver_options.{scheme}: the trained policy takes no solver options")
        if not isinstance(options, dict):
            raise ValueError(f"solver_options.{scheme}: expected a mapping of options, got {options!r}")
        unknown = sorted(set(options) - set(options_of(scheme)))
        if unknown:
            raise ValueError(f"solver_options.{scheme}: unknown option(s) {unknown}; accepted: "
                             f"{sorted(options_of(scheme))}")


def known_keys(parent: str = "") -> list[str]:
    """The keys a config node accepts, from the schemas (for "did you mean" hints): ``""`` -> the top level of
    train and evaluate, ``scenario`` / ``env`` / ``budget`` / ``logger`` / ``agent`` / ``network`` /
    ``scenario.absorption`` -> their schemas (every agent's and network's fields)."""
    import dataclasses

    from .channel.config import AbsorptionConfig, ChannelSetConfig, RaytraceConfig

    groups: dict[str, list[type]] = {
        "": [TrainConfig, EvaluateConfig], "scenario": [ScenarioConfig], "scenario.absorption": [AbsorptionConfig],
        "scenario.channel_set": [ChannelSetConfig], "scenario.raytrace": [RaytraceConfig],
        "env": [EnvConfig], "budget": [BudgetConfig], "logger": [LoggerConfig], "csi": [CSIConfig],
        "agent": list(AGENT_SCHEMAS.values()), "network": list(NETWORK_SCHEMAS.values()),
    }
    names: dict[str, None] = {}
    for schema in groups.get(parent, []):
        names.update({f.name: None for f in dataclasses.fields(schema)})
    return list(names)


# ---- memory: the replay buffer against the machine --------------------------------------------------------
def _machine_memory(device: str) -> tuple[int, int] | None:
    """(available, total) bytes where the replay buffer lives (CPU RAM + swap, or the GPU); None if unknown."""
    if str(device).startswith("cuda"):
        try:
            free, total = torch.cuda.mem_get_info(torch.device(device))
            return int(free), int(total)
        except Exception:  # noqa: BLE001  (no CUDA: resolve_device reports it)
            return None
    try:
        info = {}
        with open("/proc/meminfo") as f:
            for line in f:
                name, _, rest = line.partition(":")
                info[name] = int(rest.split()[0]) * 1024
        return info["MemAvailable"] + info.get("SwapFree", 0), info["MemTotal"] + info.get("SwapTotal", 0)
    except (OSError, KeyError, ValueError, IndexError):
        try:
            total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            return total, total
        except (ValueError, OSError, AttributeError):
            return None


def observation_features(cfg: DictConfig) -> tuple[int, int]:
    """(D_s, D_a) of the flat observation and action of an effective training config (the env's layout,
    :class:`~ris_thz.envs.ris_env.RISEnv` specs: real and imaginary parts of every block)."""
    sc, env = cfg.scenario, cfg.env
    M, K, I, N = int(sc.antennas), int(sc.users), int(sc.num_hops), int(sc.ris_elements)
    Ns = [N] * I
    prev = 2 * M * K + 2 * sum(Ns) if env.observe_prev_action else 0
    if env.observation == "cascaded":
        state = 4 * K * M + sum(2 * K * n + 2 * n * M for n in Ns)
    else:
        state = sum(2 * n * p for n, p in zip(Ns, [M] + Ns[:-1])) + (2 * K * Ns[-1] if I else 0) + 2 * K * M
    action = (2 * M * K if env.action_mode == "full" else 0) + 2 * sum(Ns)
    return prev + state, action


def check_replay_memory(cfg: DictConfig) -> None:
    """A replay agent's buffer (``agent.buffer_size`` transitions of observation, next observation, action, reward
    and flags) against the machine: ValueError when a storage tensor cannot be allocated or the transitions the
    run will store exceed the memory there; a warning when they exceed what is free now."""
    if "buffer_size" not in cfg.agent:
        return
    memory = _machine_memory(str(cfg.device))
    if memory is None:
        return
    available, total = memory
    obs, action = observation_features(cfg)
    item = 8 if cfg.env.dtype == "float64" else 4
    capacity = int(cfg.agent.buffer_size)
    stored = min(capacity, int(cfg.budget.episodes) * int(cfg.budget.episode_steps) * int(cfg.num_envs))
    env = cfg.env
    if (bool(cfg.agent.get("replay_channel_table", False)) and env.observation == "full"
            and env.channel_process == "static" and env.normalization != "vecnorm"):
        # ris_thz.training.replay.ChannelTableReplay: prev-action heads per transition, channels once per episode
        sc = cfg.scenario
        M, K, I, N = int(sc.antennas), int(sc.users), int(sc.num_hops), int(sc.ris_elements)
        head = 2 * M * K + 2 * N * I if env.observe_prev_action else 0
        rows = -(-capacity // int(cfg.budget.episode_steps)) + 2 * int(cfg.num_envs)
        table = rows * (obs - head) * item
        row = (2 * head + action + 4) * item
        largest = capacity * max(head, action, 1) * item + table
    else:
        row = (2 * obs + action + 3) * item
        largest = capacity * obs * item  # one storage tensor ("observation"), allocated at the first write
    gpu = str(cfg.device).startswith("cuda")
    needed = capacity * row if gpu else max(largest, stored * row)  # CUDA allocates it all at once
    sc = cfg.scenario
    what = (f"~{capacity * row / 2**30:.1f} GiB ({capacity} transitions x {obs} observation features at "
            f"hop={sc.num_hops}, ris_elements={sc.ris_elements}, users={sc.users}, antennas={sc.antennas}, "
            f"env.observation={cfg.env.observation})")
    fix = "lower agent.buffer_size, hop or ris_elements, or use env.observation=cascaded"
    where = "GPU memory free" if gpu else "memory (RAM + swap)"
    limit = available if gpu else total
    if needed > limit:
        raise ValueError(f"agent.buffer_size: the replay buffer takes {what}, more than the {limit / 2**30:.1f} GiB "
                         f"of {where} on this machine; {fix}")
    if not gpu and stored * row > available:
        log.warning("agent.buffer_size: the replay buffer will fill ~%.1f GiB of %s, more than the %.1f GiB free "
                    "now; %s", stored * row / 2**30, what, available / 2**30, fix)


def _typed(schemas: dict[str, type], key: str, node: dict, default: str) -> DictConfig:
    kind = node.get(key, default)
    if kind not in schemas:
        raise ValueError(f"{key}: expected one of {sorted(schemas)}, got {kind!r}")
    return OmegaConf.merge(OmegaConf.structured(schemas[kind]), node)


def structured_config(container: dict) -> DictConfig:
    """A stored (resolved) training config back under the schemas (typed nodes, typo checks): TrainConfig,
    with ``agent`` / ``network`` under the schema their ``algorithm`` / ``kind`` names."""
    container = dict(container)
    agent = _typed(AGENT_SCHEMAS, "algorithm", dict(container.pop("agent")), "ddpg")
    network = _typed(NETWORK_SCHEMAS, "kind", dict(container.pop("network")), "mlp")
    cfg = OmegaConf.merge(OmegaConf.structured(TrainConfig), container)
    cfg.agent, cfg.network = agent, network
    return cfg


def hpo_job_number(first: int, *, _root_) -> int:
    """A multirun job's number counted from ``first`` (``hydra.job.num`` + first)."""
    return int(first) + int(_root_.hydra.job.num)


def register_configs() -> None:
    from hydra.core.config_store import ConfigStore

    # run dirs: "<time>_<overrides>", or just "<time>" when nothing was overridden
    if not OmegaConf.has_resolver("prefix_nonempty"):
        OmegaConf.register_new_resolver("prefix_nonempty", run_dir_suffix)
    # a resumed Optuna search numbers its jobs from its study's next trial (ris_thz.hpo.prepare_study)
    if not OmegaConf.has_resolver("hpo_job_number"):
        OmegaConf.register_new_resolver("hpo_job_number", hpo_job_number)
    if not OmegaConf.has_resolver("default_schemes"):  # evaluate's schemes follow the scenario kind
        OmegaConf.register_new_resolver("default_schemes", default_schemes)
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    for name, schema in AGENT_SCHEMAS.items():
        cs.store(group="agent", name=f"{name}_schema", node=schema)
    for name, schema in NETWORK_SCHEMAS.items():
        cs.store(group="network", name=f"{name}_schema", node=schema)


register_configs()
