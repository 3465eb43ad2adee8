"""TD3 (agent=td3): twin critics, delayed actor / target updates, whitening of every critic copy, and a smoke
training run whose checkpoint the evaluate app loads."""

from __future__ import annotations

import json
import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from ris_thz.agents.config import NetworkConfig, TD3Config
from ris_thz.agents.td3 import TD3Agent, make_td3_agent
from ris_thz.config import CONF_DIR
from ris_thz.training import available_agents, get_agent

torch.set_num_threads(1)

OBS, ACT = 12, 6
NET = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
TINY = ["scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2"]


def _agent(**kw) -> TD3Agent:
    torch.manual_seed(0)
    cfg = TD3Config(**{"batch_size": 32, "tau": 0.1, "actor_lr": 3e-3, "critic_lr": 3e-3, "lr_decay_mode": "none",
                       **kw})
    return make_td3_agent(OBS, ACT, cfg, NET, num_envs=1, device=torch.device("cpu"))


def _batch(n=32):
    obs = torch.randn(n, OBS)
    act = torch.rand(n, ACT) * 2 - 1
    reward = -(act - 0.5).square().sum(-1, keepdim=True)
    flag = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict({"observation": obs, "action": act,
                       "next": {"observation": obs, "reward": reward, "done": flag, "terminated": flag}}, [n])


def _weights(params):
    """Weights and biases only (batch-norm running statistics move whenever a network runs in training mode)."""
    return [v for k, v in params.items(True, True) if k[-1] in ("weight", "bias")]


def _snapshot(params):
    return [p.detach().clone() for p in _weights(params)]


def _changed(before, params) -> bool:
    return any(not torch.equal(a, b) for a, b in zip(before, _weights(params)))


def test_td3_is_registered_with_its_schema():
    assert "td3" in available_agents() and get_agent("td3").schema is TD3Config


def test_td3_has_two_independent_q_networks():
    agent = _agent()
    loss = agent.loss
    assert loss.num_qvalue_nets == 2
    w = loss.qvalue_network_params["module", "head", "0", "weight"]
    assert w.shape[0] == 2 and not torch.equal(w[0], w[1])  # two differently initialised critics
    assert loss.target_qvalue_network_params["module", "head", "0", "weight"].shape[0] == 2
    _, meta = loss.value_loss(_batch())
    assert meta["pred_value"].shape == (2, 32)  # both are trained
    assert sum(p.numel() for g in agent.optim_critic.param_groups for p in g["params"]) == \
        2 * sum(p.numel() for p in agent.critic.parameters())


def test_td3_update_delays_the_actor_and_the_targets():
    agent = _agent(policy_delay=2)
    batch = _batch()
    agent.train(True)
    actor, critic = _snapshot(agent.loss.actor_network_params), _snapshot(agent.loss.qvalue_network_params)
    target = _snapshot(agent.loss.target_qvalue_network_params)
    first = agent.update(batch)
    assert not _changed(actor, agent.loss.actor_network_params)  # actor untouched after the first update
    assert _changed(critic, agent.loss.qvalue_network_params)  # critic steps every update
    assert not _changed(target, agent.loss.target_qvalue_network_params)
    assert math.isnan(float(first["loss_actor"])) and math.isfinite(float(first["loss_value"]))
    second = agent.update(batch)
    assert _changed(actor, agent.loss.actor_network_params)  # actor step on the second update
    assert _changed(target, agent.loss.target_qvalue_network_params)  # and the soft target update
    assert math.isfinite(float(second["loss_actor"])) and agent.num_updates == 2
    actor2 = _snapshot(agent.loss.actor_network_params)
    third = agent.update(batch)
    assert not _changed(actor2, agent.loss.actor_network_params)
    assert float(third["loss_actor"]) == float(second["loss_actor"])  # the last actor loss is reported


def test_td3_whitening_reaches_every_critic_and_target():
    agent = _agent()
    obs = 1e-6 * torch.randn(64, OBS) + 3e-6
    agent.fit_whitening(obs)
    loc = agent.critic.module.obs_whiten.loc
    assert loc.abs().max() > 1e-6
    for params in (agent.loss.qvalue_network_params, agent.loss.target_qvalue_network_params):
        for i in range(2):
            torch.testing.assert_close(params["module", "obs_whiten", "loc"][i], loc)
            assert bool(params["module", "obs_whiten", "fitted"][i])
    torch.testing.assert_close(agent.loss.target_actor_network_params["module", "whiten", "scale"],
                               agent.actor.module.whiten.scale)


def test_td3_state_dict_round_trip():
    agent = _agent()
    agent.train(True)
    for _ in range(3):
        agent.update(_batch())
    other = _agent()
    other.load_state_dict(agent.state_dict())
    torch.testing.assert_close(other.loss.qvalue_network_params["module", "body", "0", "weight"],
                               agent.loss.qvalue_network_params["module", "body", "0", "weight"])
    obs = TensorDict({"observation": torch.randn(4, OBS)}, [4])
    agent.train(False)
    other.train(False)
    torch.testing.assert_close(other.actor(obs.clone())["action"], agent.actor(obs.clone())["action"])
    assert other.num_updates == 3


def test_td3_rejects_bad_delay():
    with pytest.raises(ValueError, match="policy_delay"):
        _agent(policy_delay=0)


def test_td3_smoke_run_and_the_evaluate_app_loads_it(tmp_path):
    from ris_thz.evaluate import evaluate
    from ris_thz.training import run

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        train_cfg = compose("train", overrides=[*TINY, "agent=td3", "budget=smoke", "num_envs=8", "network=small",
                                                "network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]",
                                                "eval_schemes=[zf_wf]", "env.norm_samples=64", "agent.batch_size=32"])
        assert train_cfg.agent.num_qvalue_nets == 2 and train_cfg.agent.policy_delay == 2
        summary = run(train_cfg, tmp_path / "train", progress=False)
        eval_cfg = compose("evaluate", overrides=[*TINY, "num_channels=8", "schemes=[zf_wf,policy]",
                                                  f"checkpoint={tmp_path / 'train'}"])
    assert summary["label"] == "td3_heldout"
    on_disk = json.loads((tmp_path / "train" / "summary.json").read_text())
    assert {"zf_wf", "td3_heldout"} <= set(on_disk["schemes"])
    assert on_disk["train"]["updates"] > 0
    saved = (tmp_path / "train" / "config.yaml").read_text()
    assert "algorithm: td3" in saved and "action_mode: phases" in saved
    result = evaluate(eval_cfg, tmp_path / "eval")
    by = {s["scheme"]: s for s in result["summary"]}
    assert set(by) == {"zf_wf", "td3_heldout"} and by["td3_heldout"]["n"] == 8
    assert all(math.isfinite(r["sum_rate"]) and r["sum_rate"] > 0 for r in result["rows"])
