"""The fast DDPG update (plain-module twins of DDPGLoss, foreach Adam) is bit-identical to TorchRL's path."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from tensordict import TensorDict

from ris_thz.agents.config import AgentConfig, NetworkConfig
from ris_thz.agents.ddpg import FastDDPG, make_agent

OBS, ACT, W = 12, 6, 8


def _agent(cfg: AgentConfig, net: NetworkConfig):
    torch.manual_seed(0)
    return make_agent(OBS, ACT, cfg, net, num_envs=4, device=torch.device("cpu"))


def _batch(g: torch.Generator) -> TensorDict:
    return TensorDict({
        "observation": torch.randn(W, OBS, generator=g), "action": torch.rand(W, ACT, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(W, OBS, generator=g), "reward": torch.randn(W, 1, generator=g),
                 "done": torch.zeros(W, 1, dtype=torch.bool),
                 "terminated": torch.rand(W, 1, generator=g) < 0.3}}, [W])


def _same(a, b) -> bool:
    return torch.allclose(a, b, rtol=0, atol=0, equal_nan=True)


@pytest.mark.parametrize("overrides", [{}, {"gamma": 0.9, "reward_scale": 0.5, "grad_clip": 1.0},
                                       {"target_update_interval": 2, "adam": "single"},
                                       {"gamma": 0.0, "batch_norm": False}, {"gamma": 0.0}])
@pytest.mark.parametrize("train_mode", [True, False])
def test_fast_update_equals_torchrl_loss(overrides, train_mode):
    """Bit for bit, also for gamma = 0 (the bandit default), where the fast path skips the target networks'
    forward passes: then only the targets' batch-norm running statistics (which nothing reads) may differ."""
    overrides = dict(overrides)
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16], batch_norm=overrides.pop("batch_norm", True))
    cfg = replace(AgentConfig(gamma=0.99, batch_size=W), **overrides)
    slow, fast = _agent(cfg, net), _agent(cfg, net)
    slow._fast_path = lambda: None  # TorchRL's DDPGLoss + SoftUpdate
    g = torch.Generator().manual_seed(1)
    for _ in range(6):
        batch = _batch(g)
        for agent in (slow, fast):
            agent.train(train_mode)
        a, b = slow.update(batch.clone()), fast.update(batch.clone())
        assert all(_same(a[k], b[k]) for k in a), (a, b)
    assert isinstance(fast._fast, FastDDPG)
    assert fast._fast.bandit == (cfg.gamma == 0)
    sa, sb = slow.state_dict(), fast.state_dict()
    unread = ("running_mean", "running_var", "num_batches_tracked")  # of the targets, when gamma = 0
    skip = lambda k: cfg.gamma == 0 and k.startswith("target_") and k.endswith(unread)  # noqa: E731
    assert all(torch.equal(v, sb["loss"][k]) for k, v in sa["loss"].items() if not skip(k))  # nets, targets, BN
    assert any(skip(k) for k in sa["loss"]) == (cfg.gamma == 0 and net.batch_norm)
    for opt in ("optim_actor", "optim_critic"):
        for k, s in sa[opt]["state"].items():
            assert torch.equal(s["exp_avg"], sb[opt]["state"][k]["exp_avg"])


def test_foreach_adam_equals_the_single_tensor_loop_and_fused_is_opt_in():
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
    agents = {impl: _agent(AgentConfig(batch_size=W, adam=impl), net) for impl in ("foreach", "single", "fused")}
    assert agents["foreach"].optim_actor.defaults["foreach"] is True
    assert agents["fused"].optim_critic.defaults["fused"] is True
    g = torch.Generator().manual_seed(2)
    for _ in range(4):
        batch = _batch(g)
        for agent in agents.values():
            agent.train(True)
            agent.update(batch.clone())
    pf, ps = (dict(agents[k].loss.named_parameters()) for k in ("foreach", "single"))
    assert all(torch.equal(pf[k], ps[k]) for k in pf)
    with pytest.raises(ValueError, match="agent.adam"):
        _agent(AgentConfig(batch_size=W, adam="sgd"), net)


def test_a_loaded_agent_rebuilds_its_twins_on_the_loaded_tensors():
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
    a, b = _agent(AgentConfig(batch_size=W), net), _agent(AgentConfig(batch_size=W), net)
    g = torch.Generator().manual_seed(3)
    for agent in (a, b):
        agent.train(True)
        agent.update(_batch(g))
    b.load_state_dict(a.state_dict())
    assert b._fast is None
    b.update(_batch(g))
    fast, loss = b._fast, b.loss
    for twin, params in ((fast.actor_target, loss.target_actor_network_params),
                         (fast.critic_target, loss.target_value_network_params)):
        shared = {t.data_ptr() for t in params.values(True, True)}
        assert {t.data_ptr() for t in [*twin.parameters(), *twin.buffers()]} == shared
