"""Composition of the training config (conf/train.yaml + groups) through Hydra's compose API."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from hydra_cache import compose_cached
from ris_thz.config import CONF_DIR
from ris_thz.config import effective_config


def _compose(overrides=(), hydra_cfg=False):
    if not hydra_cfg:  # (the Hydra node holds the working directory: composed afresh)
        return compose_cached("train", overrides)
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("train", overrides=list(overrides), return_hydra_config=hydra_cfg)


def test_defaults_compose_and_resolve():
    """The default agent is the learner that measures best held-out (sumrate + the GNN it brings);
    agent=ddpg brings its own MLP preset, and network=<preset> still replaces either."""
    cfg = _compose()
    assert cfg.agent.name == "sumrate" and cfg.network.name == "gnn" and cfg.budget.name == "quick"
    assert cfg.logger.backend == "csv" and cfg.mode == "heldout"
    eff = effective_config(cfg)
    assert eff.env.action_mode == "phases" and eff.env.keep_state  # the GNN reads the raw channels
    OmegaConf.to_container(eff, resolve=True)
    cfg = _compose(["agent=ddpg"])
    assert cfg.agent.name == "ddpg" and cfg.network.name == "small"
    assert cfg.agent.actor_lr == cfg.lr  # mu_a defaults to the top-level lr
    eff = effective_config(cfg)
    assert eff.env.action_mode == "phases"  # agent=ddpg pins phases mode
    assert eff.env.episode_steps == cfg.budget.episode_steps
    assert _compose(["agent=ddpg", "network=paper"]).network.name == "paper"
    assert _compose(["network=small"]).agent.name == "sumrate"


def test_paper_knobs_reach_the_scenario():
    cfg = _compose(["hop=2", "users=32"])
    assert cfg.scenario.num_hops == 2 and cfg.scenario.users == 32


def test_paper_recipe_and_init_alias():
    eff = effective_config(_compose(["agent=ddpg_paper", "init=method2", "mode=online", "budget=smoke"]))
    assert eff.env.action_mode == "full" and eff.agent.gamma == 0.99 and eff.agent.batch_size == 16
    assert eff.env.init == "method2"
    assert eff.num_envs == eff.budget.eval_channels  # online: env b serves evaluation channel b


@pytest.mark.parametrize("override", ["agent.gama=0.5", "usres=4", "agent.batch_size=many", "network=tiny"])
def test_typos_and_bad_types_are_rejected(override):
    with pytest.raises(ConfigCompositionException):
        _compose([override])


def test_bad_mode_is_a_value_error():
    with pytest.raises(ValueError, match="mode"):
        effective_config(_compose(["mode=offline"]))


@pytest.mark.parametrize("launcher", ["parallel", "local", "slurm"])
def test_launcher_configs_compose(launcher):
    cfg = _compose([f"hydra/launcher={launcher}"], hydra_cfg=True)
    assert "Launcher" in cfg.hydra.launcher._target_
    assert cfg.hydra.sweep.dir.startswith("runs/multirun")


def test_sweep_overrides_parse_and_every_point_composes():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(["hop=1,2", "users=4,32", "budget=smoke"])
    sweeps = {o.key_or_group: list(o.sweep_iterator()) for o in parsed if o.is_sweep_override()}
    assert sweeps == {"hop": [1, 2], "users": [4, 32]}
    for hop in sweeps["hop"]:
        for users in sweeps["users"]:
            cfg = _compose([f"hop={hop}", f"users={users}", "budget=smoke"])
            assert (cfg.scenario.num_hops, cfg.scenario.users) == (hop, users)


@pytest.mark.parametrize("overrides, action_mode, precoder", [
    ([], "phases", "zf_wf"),                                                  # agent=ddpg preset, K <= M
    (["users=12"], "phases", "rzf"),                                          # auto precoder for K > M
    (["agent=ddpg_paper"], "full", "zf_wf"),                                  # the paper's full action
    (["agent=ddpg_paper", "env.action_mode=phases"], "phases", "zf_wf"),      # explicit env key wins
    (["env.phases_precoder=wmmse"], "phases", "wmmse"),
    (["env.action_mode=full"], "full", "zf_wf"),
])
def test_explicit_env_keys_win_over_the_agent_preset(overrides, action_mode, precoder):
    eff = effective_config(_compose(["agent=ddpg", *overrides]))  # the DDPG presets (the default is sumrate)
    assert (eff.env.action_mode, eff.env.phases_precoder) == (action_mode, precoder)


def test_online_mode_serves_one_channel_per_env(caplog):
    eff = effective_config(_compose(["mode=online", "num_envs=8", "budget.eval_channels=16"]))
    assert eff.num_envs == 16
    assert "num_envs=8 replaced by budget.eval_channels=16" in caplog.text


def test_run_dir_names_stay_legal_and_unique_for_long_override_lists():
    from ris_thz.config import RUN_DIR_NAME_MAX, run_dir_suffix

    assert run_dir_suffix("") == "" and run_dir_suffix("hop=2") == "_hop=2"
    long_a, long_b = "x" * 300 + "a", "x" * 300 + "b"
    a, b = run_dir_suffix(long_a), run_dir_suffix(long_b)
    assert len(a) <= RUN_DIR_NAME_MAX + 1 and a != b  # cut, and the hash keeps them apart
