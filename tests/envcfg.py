"""A minimal top-level config for building envs in tests (what ``make_env`` reads), shared by the test files."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from omegaconf import OmegaConf

from ris_thz.channel.config import ScenarioConfig
from ris_thz.envs import EnvConfig


@dataclass
class TopConfig:
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    seed: int = 0
    device: str = "cpu"
    num_envs: int = 4
    distance_range: Optional[list[float]] = None  # training over the cell


def env_cfg(*, hops: int, users: int, antennas: int, n: int, num_envs: int, seed: int = 0, kind: str = "iid",
            scenario: dict | None = None, **env):
    """TopConfig with the given sizes, scenario fields and env fields."""
    cfg = OmegaConf.structured(TopConfig)
    cfg.scenario = OmegaConf.merge(cfg.scenario, dict(kind=kind, num_hops=hops, users=users, antennas=antennas,
                                                      ris_elements=n, **(scenario or {})))
    cfg.env = OmegaConf.merge(cfg.env, env)
    cfg.seed, cfg.num_envs = seed, num_envs
    return cfg
