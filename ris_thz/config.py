"""Top-level Hydra schemas (structured configs registered in the ConfigStore) and the conversion of a composed
config into the one a run uses.

The YAML files in ``conf/`` compose *into* these dataclasses, so a typo in an override or a value of the
wrong type is rejected at composition time. Short top-level keys (``hop``, ``users``, ...) are the paper's
symbols; the scenario preset interpolates them (``num_hops: ${hop}``), see the notation table in docs/modelling.md.
Each group's schema (and the ranges on its fields) sits with its package: ``channel.config.ScenarioConfig``,
``envs.config.EnvConfig``, ``agents.config`` (agents, networks, budget), ``channel.csi.CSIConfig``.

* :func:`effective_config` -- composed config -> the config a training run uses (stored with its results),
  after :func:`ris_thz.validation.validate_train_config` (ranges, messages naming the key the user typed);
* :func:`structured_config` -- a stored config back under the schemas (checkpoints, resume);
* :func:`known_keys` -- the keys each node accepts (the CLI's "did you mean" hints).
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import II, MISSING, DictConfig, OmegaConf, open_dict

from .agents.config import AGENT_SCHEMAS, NETWORK_SCHEMAS, BudgetConfig
from .channel.config import ScenarioConfig
from .channel.csi import CSIConfig
from .envs.config import EnvConfig
from .preflight import check_replay_memory
from .rundir import RUN_DIR_NAME_MAX, conf_dir, run_dir_suffix  # noqa: F401  (run-dir naming, re-exported)
from .runtime import resolve_device  # noqa: F401  (device parsing, re-exported for the apps)
from .validation import (OBJECTIVES, agent_env_keys, check_objective, short_key,  # noqa: F401  (re-exported)
                         validate_evaluate_config, validate_train_config)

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
    distance: float = 10.0  # d in m (the held-out evaluation distance)
    phase_bits: int = 0  # b-bit RIS phases (0 = continuous, the paper); scenario.phase_bits
    ris_amplitude: str = "ideal"  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020); scenario.ris_beta_min / _phi_rad / _alpha
    subcarriers: int = 1  # S OFDM subcarriers across the bandwidth (1 = narrowband, the paper); scenario.subcarriers
    ris_ttd: bool = False  # true-time-delay RIS elements (no beam squint; subcarriers > 1); scenario.ris_ttd
    lr: float = 1e-3  # mu_a = mu_c
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N
    csi_nmse: float = 0.0  # CSI error NMSE, linear (0 = perfect CSI; 0.01 = -20 dB); csi.nmse, csi.model=gaussian|cascaded (ris_thz.channel.csi)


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


MODES = ("heldout", "online")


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
