"""The loop's one-step collector yields what TorchRL's Collector(frames_per_batch=B) yields, bit for bit, and
leaves the global RNG where it leaves it (random frames, the exploration noise, resets at episode ends), with
the agent's unwrapped acting (:meth:`ris_thz.agents.ddpg.Agent.act`) against its TensorDictSequential policy."""

from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector

from envcfg import env_cfg
from ris_thz.agents.config import AgentConfig, NetworkConfig
from ris_thz.agents.ddpg import make_agent
from ris_thz.envs import make_env
from ris_thz.training.collect import StepCollector, fast_step_ok, step_and_maybe_reset
from ris_thz.training.resume import env_state, load_env_state


def _setup(num_envs: int, exploration: str):
    torch.manual_seed(0)
    env = make_env(env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=num_envs, episode_steps=5))
    env.set_seed(0)
    obs_dim, action_dim = int(env.observation_spec["observation"].shape[-1]), int(env.action_spec.shape[-1])
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
    agent = make_agent(obs_dim, action_dim, AgentConfig(exploration=exploration), net, num_envs=num_envs,
                       device=torch.device("cpu"), env=env)
    agent.train(False)
    return env, agent


def _collect(collector, steps: int) -> list:
    out = []
    for data in collector:
        out.append(data.reshape(-1).exclude("collector").clone())
        if len(out) == steps:
            break
    return out


@pytest.mark.parametrize("num_envs,exploration", [(1, "gaussian"), (3, "gaussian"), (2, "ou")])
def test_step_collector_equals_torchrl_collector(num_envs, exploration):
    env, agent = _setup(num_envs, exploration)
    random_frames, steps = 4 * num_envs, 13  # random actions, then the policy; episodes of 5 steps: resets
    start_env, start_rng = env_state(env), torch.get_rng_state()
    start_noise = {k: v.clone() for k, v in agent.exploration.state_dict().items()}

    ours = StepCollector(env, agent.act, total_frames=100 * num_envs, init_random_frames=random_frames)
    a = _collect(ours, steps)
    ours.shutdown()
    rng_a, carrier_a = torch.get_rng_state(), ours._carrier

    load_env_state(env, start_env)
    torch.set_rng_state(start_rng)
    agent.exploration.load_state_dict(start_noise)
    theirs = Collector(env, agent.policy, frames_per_batch=num_envs, total_frames=100 * num_envs,
                       init_random_frames=random_frames, device="cpu", auto_register_policy_transforms=False)
    b = _collect(theirs, steps)
    rng_b, carrier_b = torch.get_rng_state(), theirs._carrier.exclude("collector").clone()
    theirs.shutdown()

    assert len(a) == len(b) == steps
    for t, (x, y) in enumerate(zip(a, b)):
        assert set(x.keys(True, True)) == set(y.keys(True, True)), t
        for key in x.keys(True, True):
            assert torch.equal(x.get(key), y.get(key)), (t, key)
    assert torch.equal(rng_a, rng_b)
    assert agent._act_plain == (exploration == "gaussian")  # OU: the policy itself
    for key in carrier_b.keys(True, True):
        assert torch.equal(carrier_a.get(key), carrier_b.get(key)), key


def test_step_collector_stops_at_total_frames_and_keeps_grad_mode():
    env, agent = _setup(2, "gaussian")
    collector = StepCollector(env, agent.policy, total_frames=6, init_random_frames=2)
    seen = []
    for data in collector:
        seen.append(data.batch_size)
        assert torch.is_grad_enabled()  # the loop's updates between steps need autograd
    assert seen == [torch.Size([2])] * 3


def _same(x, y, where):
    assert set(x.keys(True, True)) == set(y.keys(True, True)), where
    for key in x.keys(True, True):
        assert torch.equal(x.get(key), y.get(key)), (where, key)


@pytest.mark.parametrize("num_envs,env_kw", [
    (1, {}), (3, {}), (2, {"keep_state": True}), (2, {"fused_features": False}),
    (2, {"action_mode": "phases", "normalization": "none"}),
])
def test_fast_step_equals_step_and_maybe_reset(num_envs, env_kw):
    """The collector's own env step against TorchRL's ``step_and_maybe_reset``: both outputs key by key, bit for
    bit, over episode ends (resets), with the env's and the global RNG where TorchRL leaves them."""
    torch.manual_seed(1)
    env = make_env(env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=num_envs, episode_steps=3, **env_kw))
    env.set_seed(0)
    assert fast_step_ok(env)
    start_env, start_rng = env_state(env), torch.get_rng_state()
    runs = []
    for step in (step_and_maybe_reset, lambda e, td: e.step_and_maybe_reset(td)):
        load_env_state(env, start_env)
        torch.set_rng_state(start_rng)
        carrier, seen = env.reset(), []
        for t in range(8):  # 8 steps of 3-step episodes: two resets
            carrier.set("action", 2 * torch.rand(env.action_spec.shape) - 1)
            data, carrier = step(env, carrier)
            seen.append((data.clone(), carrier.clone()))
        runs.append((seen, env.base_env._rng.get_state(), torch.get_rng_state()))
    (ours, env_rng_a, rng_a), (theirs, env_rng_b, rng_b) = runs
    for t, ((d_a, c_a), (d_b, c_b)) in enumerate(zip(ours, theirs)):
        _same(d_a, d_b, ("data", t))
        _same(c_a, c_b, ("carrier", t))
    assert bool(theirs[2][0].get(("next", "done")).all())  # an episode end was among the compared steps
    assert torch.equal(env_rng_a, env_rng_b) and torch.equal(rng_a, rng_b)


def test_fast_step_refused_where_it_would_differ():
    env = make_env(env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=2, episode_steps=3))
    assert fast_step_ok(env)
    env.base_env.run_type_checks = True  # TorchRL's spec checks: only its own step runs them
    assert not fast_step_ok(env)
