"""Actor / critic layout, learning-rate schedule and one DDPG update (no environment needed)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from ris_thz.agents.config import AgentConfig, NetworkConfig
from ris_thz.agents.ddpg import LRSchedule, make_agent
from ris_thz.agents.networks import Whiten, make_actor, make_critic

OBS, ACT = 12, 6


def test_actor_and_critic_follow_the_paper_layout():
    cfg = NetworkConfig(actor_hidden=[16, 8], critic_hidden=[16, 8])
    actor = make_actor(OBS, ACT, cfg).module.body
    kinds = [type(m) for m in actor]
    # input layer, ReLU, batch norm between the two hidden layers, hidden layer, ReLU, output layer, tanh
    assert kinds == [nn.Linear, nn.ReLU, nn.BatchNorm1d, nn.Linear, nn.ReLU, nn.Linear, nn.Tanh]
    critic = make_critic(OBS, ACT, cfg).module
    layers = [*critic.head, *critic.body]
    assert [type(m) for m in layers] == [nn.Linear, nn.Tanh, nn.BatchNorm1d, nn.Linear, nn.Tanh, nn.Linear]
    assert critic.head[0].in_features == OBS and critic.body[0].in_features == 16 + ACT  # action joins at layer 2
    assert critic.body[-1].out_features == 1


def test_networks_accept_batched_leading_dims_and_stay_bounded():
    actor = make_actor(OBS, ACT, NetworkConfig(actor_hidden=[16, 16]))
    td = actor(TensorDict({"observation": 100 * torch.randn(3, 5, OBS)}, batch_size=[3, 5]))
    assert td["action"].shape == (3, 5, ACT) and td["action"].abs().max() <= 1


def test_whitening_fits_per_feature_stats():
    w = Whiten(3)
    x = torch.randn(1000, 3) * torch.tensor([1e-6, 1.0, 0.0]) + torch.tensor([0.0, 5.0, 2.0])
    w.fit(x)
    y = w(x)
    assert torch.allclose(y.mean(0), torch.zeros(3), atol=1e-3)
    assert torch.allclose(y[:, :2].std(0), torch.ones(2), atol=1e-2)  # constant feature keeps unit scale


@pytest.mark.parametrize("mode,after_steps,after_episodes", [
    ("per_step", 1e-3 * 0.995**3, 1e-3 * 0.995**3),
    ("per_episode", 1e-3, 1e-3 * 0.995**2),
    ("weight_decay", 1e-3, 1e-3),
    ("none", 1e-3, 1e-3),
])
def test_lr_decay_modes(mode, after_steps, after_episodes):
    opt = torch.optim.Adam([nn.Parameter(torch.zeros(1))], lr=1e-3)
    sched = LRSchedule([opt], mode, 0.005, min_lr=0.0)
    for _ in range(3):
        sched.after_update()
    assert sched.lrs()[0] == pytest.approx(after_steps)
    for _ in range(2):
        sched.after_episode()
    assert sched.lrs()[0] == pytest.approx(after_episodes)


def test_lr_decay_rejects_unknown_mode():
    with pytest.raises(ValueError, match="lr_decay_mode"):
        LRSchedule([], "exponential", 0.005, 0.0)


def _batch(n=32):
    obs = torch.randn(n, OBS)
    act = torch.rand(n, ACT) * 2 - 1
    reward = -(act - 0.5).square().sum(-1, keepdim=True)  # a bandit with its optimum at a = 0.5
    flag = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict({"observation": obs, "action": act,
                       "next": {"observation": obs, "reward": reward, "done": flag, "terminated": flag}}, [n])


@pytest.mark.parametrize("weight_decay", [False, True])
def test_update_trains_critic_and_actor_and_soft_updates_targets(weight_decay):
    torch.manual_seed(0)
    acfg = AgentConfig(gamma=0.0, batch_size=32, tau=0.1, actor_lr=3e-3, critic_lr=3e-3,
                       lr_decay_mode="weight_decay" if weight_decay else "none")
    agent = make_agent(OBS, ACT, acfg, NetworkConfig(actor_hidden=[32, 32], critic_hidden=[32, 32]),
                       num_envs=4, device=torch.device("cpu"))
    actor_before = [p.detach().clone() for p in agent.actor.parameters()]
    target_before = agent.loss.target_value_network_params.clone()
    agent.train(True)
    first = agent.update(_batch())
    for _ in range(150):
        last = agent.update(_batch())
    assert agent.num_updates == 151
    assert float(last["loss_value"]) < float(first["loss_value"])
    assert any(not torch.equal(a, p) for a, p in zip(actor_before, agent.actor.parameters()))
    moved = [(a - b).abs().max() for a, b in zip(target_before.values(True, True),
                                                 agent.loss.target_value_network_params.values(True, True))
             if a.is_floating_point()]
    assert max(moved) > 0
    agent.train(False)
    act = agent.actor(TensorDict({"observation": torch.randn(64, OBS)}, [64]))["action"]
    reward = -(act - 0.5).square().sum(-1).mean()
    assert reward > -2.5  # a uniformly random action scores -3.5 on average, the optimum 0


def test_exploration_anneals_per_env_step():
    agent = make_agent(OBS, ACT, AgentConfig(exploration_sigma_init=0.4, exploration_sigma_end=0.1,
                                             exploration_annealing_frames=40),
                       NetworkConfig(actor_hidden=[8, 8], critic_hidden=[8, 8]), num_envs=4, device=torch.device("cpu"))
    for _ in range(10):  # 10 env steps x 4 envs = 40 frames
        agent.exploration.step(1)
    assert float(agent.exploration.sigma) == pytest.approx(0.1)


def test_bad_agent_config_is_a_value_error():
    with pytest.raises(ValueError, match="agent.gamma"):
        make_agent(OBS, ACT, AgentConfig(gamma=1.5), NetworkConfig(), num_envs=1, device=torch.device("cpu"))
    with pytest.raises(ValueError, match="activation"):
        make_agent(OBS, ACT, AgentConfig(), NetworkConfig(critic_activation="swish"), num_envs=1,
                   device=torch.device("cpu"))


@pytest.mark.parametrize("layer", [0, 1])
def test_critic_action_layer_places_the_action_and_q_depends_on_it(layer):
    cfg = NetworkConfig(critic_hidden=[16, 16], batch_norm=True, whiten_inputs=False, critic_action_layer=layer)
    critic = make_critic(6, 3, cfg).module
    first = critic.head[0]
    assert first.in_features == (6 + 3 if layer == 0 else 6)
    assert critic.body[0].in_features == (16 + 3 if layer == 1 else 16)
    critic.eval()
    obs, act = torch.randn(5, 6), torch.randn(5, 3, requires_grad=True)
    q = critic(obs, act)
    assert q.shape == (5, 1)
    (grad,) = torch.autograd.grad(q.sum(), act)
    assert bool((grad.abs().sum(-1) > 0).all())  # the actor loss gets a gradient through Q(s, a) either way


def test_critic_action_layer_rejects_other_values():
    with pytest.raises(ValueError, match="critic_action_layer"):
        make_critic(6, 3, NetworkConfig(critic_hidden=[16, 16], critic_action_layer=2))
