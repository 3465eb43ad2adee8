"""Top-level Hydra schemas (structured configs registered in the ConfigStore).

The YAML files in ``conf/`` compose *into* these dataclasses, so a typo in an override or a value of the
wrong type is rejected at composition time. Short top-level keys (``hop``, ``users``, ...) are the paper's
symbols; the scenario preset interpolates them (``num_hops: ${hop}``), see README's notation table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from .agents.config import AgentConfig, BudgetConfig, NetworkConfig
from .channel.config import ScenarioConfig
from .envs.config import EnvConfig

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
    agent: AgentConfig = MISSING
    network: NetworkConfig = MISSING
    budget: BudgetConfig = MISSING
    logger: LoggerConfig = MISSING
    mode: str = "heldout"  # heldout (train on fresh channels, evaluate on unseen ones) | online
    num_envs: Optional[int] = None  # batched environments B; None -> 64 (heldout) / budget.eval_channels (online)
    eval_schemes: list[str] = field(default_factory=lambda: ["zf_no_ris", "zf_wf", "method2", "ao"])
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


def register_configs() -> None:
    # run dirs: "<time>_<overrides>", or just "<time>" when nothing was overridden
    if not OmegaConf.has_resolver("prefix_nonempty"):
        OmegaConf.register_new_resolver("prefix_nonempty", lambda text, sep="_": f"{sep}{text}" if text else "")
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)


register_configs()
