"""DRL environment of paper Section IV.B: batched TorchRL env, observation transforms and the factory."""

from .config import EnvConfig
from .factory import make_base_env, make_env, scenario_power, scenario_sampler, unwrap
from .ris_env import PoolSource, RISEnv, ScenarioSource, validate_env_config
from .transforms import ComplexSplit, build_transforms, estimate_observation_stats, feature_keys

__all__ = [
    "ComplexSplit", "EnvConfig", "PoolSource", "RISEnv", "ScenarioSource", "build_transforms",
    "estimate_observation_stats", "feature_keys", "make_base_env", "make_env", "scenario_power",
    "scenario_sampler", "unwrap", "validate_env_config",
]
