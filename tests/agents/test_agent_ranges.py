"""One rule per range: a DDPG / TD3 config built in code (validate_agent_config, LRSchedule) and the same value
typed on the train command line (validate_train_config) are refused with the same message, from the same
check (ris_thz.agents.config.check_agent); the env's ranges likewise (validate_env_config vs the app)."""

from __future__ import annotations

import pytest
from hydra_cache import compose_cached

from ris_thz.agents.config import DDPGConfig, TD3Config
from ris_thz.agents.ddpg import LRSchedule, validate_agent_config
from ris_thz.envs import EnvConfig
from ris_thz.envs.ris_env import validate_env_config
from ris_thz.validation import validate_train_config

SMALL = ["hop=1", "users=2", "antennas=2", "ris_elements=4", "budget=smoke"]


def _app_error(overrides) -> str:
    with pytest.raises(ValueError) as err:
        validate_train_config(compose_cached("train", [*SMALL, *overrides]))
    return str(err.value)


@pytest.mark.parametrize("field, value", [("gamma", 2.0), ("tau", 0.0), ("batch_size", 0), ("critic_lr", -1e-3),
                                          ("exploration_sigma_end", -0.1), ("lr_decay", 1.5)])
def test_code_and_command_line_give_the_same_message(field, value):
    with pytest.raises(ValueError) as err:
        validate_agent_config(DDPGConfig(**{field: value}))
    assert str(err.value) == _app_error(["agent=ddpg", f"agent.{field}={value}"])
    assert str(err.value).startswith(f"agent.{field}: must be ")


def test_lr_schedule_uses_the_same_rule():
    with pytest.raises(ValueError) as err:
        LRSchedule([], "per_episode", 1.5, 0.0)
    assert str(err.value) == _app_error(["agent=ddpg", "agent.lr_decay=1.5"])
    LRSchedule([], "inverse_time", 1.5, 0.0)  # lambda >= 0 under inverse_time, as the app allows
    assert "agent.lr_decay: must be" not in (_app_error(["agent=ddpg", "agent.lr_decay_mode=inverse_time",
                                                          "agent.lr_decay=1.5", "agent.gamma=2"]))


def test_td3_fields_and_valid_configs():
    validate_agent_config(DDPGConfig())
    validate_agent_config(TD3Config())
    with pytest.raises(ValueError, match=r"^agent\.batch_size: must be <= agent\.buffer_size=8, got 16$"):
        validate_agent_config(DDPGConfig(buffer_size=8, batch_size=16))


def test_env_ranges_are_one_rule():
    with pytest.raises(ValueError) as err:
        validate_env_config(EnvConfig(correlation=1.5, action_mode="full", phases_precoder="zf_wf"), antennas=2,
                            users=2, num_hops=1)
    assert str(err.value) == _app_error(["env.correlation=1.5"])
    assert str(err.value) == "env.correlation: must be a finite number in [0, 1], got 1.5"
