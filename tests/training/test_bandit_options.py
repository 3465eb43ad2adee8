"""Contextual-bandit options of the DDPG app (env.reward_baseline, env.observe_prev_action) and the
deterministic single-action report in summary.json."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from ris_thz.channel.config import ScenarioConfig
from ris_thz.config import CONF_DIR
from ris_thz.envs import EnvConfig, make_base_env, make_env
from ris_thz.train import run


def _scenario(hops=1, users=2, antennas=4, n=4):
    return OmegaConf.merge(OmegaConf.structured(ScenarioConfig),
                           dict(kind="iid", num_hops=hops, users=users, antennas=antennas, ris_elements=n))


@pytest.mark.parametrize("hops", [1, 2])
@pytest.mark.parametrize("mode", ["phases", "full"])
def test_theta_one_baseline_is_subtracted_from_the_reward(hops, mode):
    env_cfg = EnvConfig(episode_steps=3, action_mode=mode, phases_precoder="zf_wf", reward_baseline="theta_one")
    base = make_base_env(_scenario(hops=hops), env_cfg, batch_size=8, seed=3)
    td = base.reset()
    expected = base.baseline_rate(base.channels())
    gen = torch.Generator().manual_seed(0)
    out = base.step(td.set("action", torch.randn(base.action_spec.shape, generator=gen)))["next"]
    assert torch.allclose(out["reward"].squeeze(-1), out["sum_rate"] - expected, atol=1e-4)
    assert bool((out["sum_rate"] > 0).all())  # the reported rate stays absolute
    if mode == "phases":  # theta = 1 ([Re, Im] = [1, 0] per element) reproduces the baseline: zero advantage
        ones = torch.cat([torch.ones(8, n) if k == 0 else torch.zeros(8, n)
                          for n in base.Ns for k in (0, 1)], -1)
        out = base.step(out.set("action", ones))["next"]
        assert torch.allclose(out["reward"].squeeze(-1), torch.zeros(8), atol=1e-3)


def test_observe_prev_action_false_drops_exactly_the_previous_action():
    def cfg(observe):
        c = OmegaConf.create(dict(scenario=_scenario(), seed=0, device="cpu", num_envs=4,
                                  env=OmegaConf.merge(OmegaConf.structured(EnvConfig),
                                                      dict(norm_samples=64, action_mode="phases",
                                                           observe_prev_action=observe))))
        return c

    with_prev, without = make_env(cfg(True)), make_env(cfg(False))
    M, K, N = 4, 2, 4
    d_with = with_prev.observation_spec["observation"].shape[-1]
    d_without = without.observation_spec["observation"].shape[-1]
    assert d_with - d_without == 2 * M * K + 2 * N
    td = without.rollout(3)
    assert td["next", "observation"].shape[-1] == d_without
    # channel-only state: the observation does not change within a static episode whatever the action
    assert torch.allclose(td["observation"][:, 0], td["observation"][:, 2])


def test_residual_needs_the_previous_action_in_the_state():
    with pytest.raises(ValueError, match="observe_prev_action"):
        make_base_env(_scenario(), EnvConfig(residual=True, observe_prev_action=False), batch_size=2)


def test_bandit_recipe_runs_and_reports_the_single_action(tmp_path):
    overrides = [
        "agent=ddpg", "scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2", "budget=smoke", "num_envs=8",
        "network=small", "network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]", "eval_schemes=[zf_wf]",
        "env.norm_samples=64", "agent.batch_size=32", "logger.log_interval=5", "budget.episode_steps=1",
        "budget.episodes=20", "env.reward_baseline=theta_one", "env.observe_prev_action=false",
        "agent.updates_per_batch=2", "agent.eval_noise_sigma=0.1",
    ]
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=overrides)
    summary = run(cfg, tmp_path, progress=False)
    single = summary["policy_single_action"]
    assert single["mean_sum_rate"] > 0 and single["random_phases_mean_sum_rate"] > 0
    assert set(single["ratio_to"]) == {"zf_wf"}
    assert summary["train"]["updates"] > 0 and summary["train"]["updates"] % 2 == 0  # updates_per_batch=2
    assert summary["train"]["episodes"] == 20  # one fresh channel draw per env step (T = 1)
