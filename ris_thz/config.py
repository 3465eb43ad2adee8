"""Top-level Hydra schemas (structured configs registered in the ConfigStore) and the rules that turn a
composed config into the one a run uses.

The YAML files in ``conf/`` compose *into* these dataclasses, so a typo in an override or a value of the
wrong type is rejected at composition time. Short top-level keys (``hop``, ``users``, ...) are the paper's
symbols; the scenario preset interpolates them (``num_hops: ${hop}``), see README's notation table.

* :func:`effective_config` -- composed config -> the config a training run uses (stored with its results);
* :func:`structured_config` -- a stored config back under the schemas (checkpoints, resume);
* :func:`agent_env_keys` -- the agent preset -> env key resolution (one place).
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import torch
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict

from .agents.config import AGENT_SCHEMAS, NETWORK_SCHEMAS, BudgetConfig
from .channel.config import ScenarioConfig
from .envs.config import EnvConfig, resolve_auto

log = logging.getLogger(__name__)

CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")  # not relative: works from console scripts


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
    lr: float = 1e-3  # mu_a = mu_c
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N


HELDOUT_NUM_ENVS = 64  # default B when training on fresh channels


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
    eval_schemes: list[str] = field(default_factory=lambda: ["zf_no_ris", "zf_wf", "wmmse", "method2", "align", "ao"])
    init: Optional[str] = None  # alias of env.init (random | method1 | method2); None keeps env.init
    resume: Optional[str] = None  # a run dir to continue
    out_dir: Optional[str] = None  # default: Hydra's run dir


@dataclass
class EvaluateConfig(PaperKnobs):
    scenario: ScenarioConfig = MISSING
    schemes: list[str] = field(default_factory=lambda: ["zf_no_ris", "zf_wf", "method2", "ao", "rcg"])
    num_channels: int = 256
    distances: list[float] = field(default_factory=list)  # empty -> [distance]
    solver_options: dict[str, Any] = field(default_factory=dict)  # per scheme: {ao: {max_iters: 500}}
    checkpoint: Optional[str] = None  # a training run dir or checkpoint file, for the `ddpg` scheme
    batch_size: int = 256  # channels solved at once
    out_dir: Optional[str] = None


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


POLISH_SOLVERS = ("ao", "rcg")  # iterative solvers that accept the policy's phases as their start


def effective_config(cfg: DictConfig) -> DictConfig:
    """The config a training run actually uses (stored in config.yaml and in checkpoints).

    * ``init`` (top level, optional) -> ``env.init``;
    * :func:`agent_env_keys` -> ``env.action_mode`` / ``env.phases_precoder``;
    * ``budget.episode_steps`` -> ``env.episode_steps`` (T);
    * ``network=gnn`` -> ``env.keep_state=true`` (the GNN reads the raw channels);
    * ``mode=online`` -> ``num_envs = budget.eval_channels`` (env b serves channel b); heldout default 64.
    """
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
            cfg.num_envs = HELDOUT_NUM_ENVS
    b = cfg.budget
    for name in ("episodes", "episode_steps", "eval_channels", "eval_refine_steps", "checkpoint_interval"):
        if int(b[name]) < 1:
            raise ValueError(f"budget.{name}: must be >= 1, got {b[name]}")
    if int(b.eval_polish_iters) < 0:
        raise ValueError(f"budget.eval_polish_iters: must be >= 0, got {b.eval_polish_iters}")
    if b.eval_polish_solver not in POLISH_SOLVERS:
        raise ValueError(f"budget.eval_polish_solver: expected one of {list(POLISH_SOLVERS)}, "
                         f"got {b.eval_polish_solver!r}")
    if int(cfg.num_envs) < 1:
        raise ValueError(f"num_envs: must be >= 1, got {cfg.num_envs}")
    if cfg.logger.log_interval < 1:
        raise ValueError(f"logger.log_interval: must be >= 1, got {cfg.logger.log_interval}")
    return cfg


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


def register_configs() -> None:
    from hydra.core.config_store import ConfigStore

    # run dirs: "<time>_<overrides>", or just "<time>" when nothing was overridden
    if not OmegaConf.has_resolver("prefix_nonempty"):
        OmegaConf.register_new_resolver("prefix_nonempty", lambda text, sep="_": f"{sep}{text}" if text else "")
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    for name, schema in AGENT_SCHEMAS.items():
        cs.store(group="agent", name=f"{name}_schema", node=schema)
    for name, schema in NETWORK_SCHEMAS.items():
        cs.store(group="network", name=f"{name}_schema", node=schema)


register_configs()
