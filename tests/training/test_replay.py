"""The channel-table replay stores the static channel part of the observation once per env and episode and
gives back exactly what the plain buffer would: same transitions, same sampled indices, same numbers."""

from __future__ import annotations

import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from hydra_cache import compose_cached
from ris_thz.config import CONF_DIR, effective_config
from ris_thz.envs import make_env
from ris_thz.training.replay import REPLAY_KEYS, ChannelTableReplay, channel_table_layout, make_replay_buffer


def _cfg(*overrides):
    return effective_config(compose_cached("train", ["agent=ddpg", "budget=smoke", "num_envs=3", *overrides]))


def _rollout(env, steps: int, seed: int = 0):
    """``steps`` collected batches (flat [B]) with random actions, auto-reset as the collector does."""
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    out = []
    for _ in range(steps):
        a = 2 * torch.rand(env.action_spec.shape, generator=gen) - 1
        td = td.set("action", a.to(env.action_spec.dtype))
        stepped, td = env.step_and_maybe_reset(td)
        out.append(stepped.select(*REPLAY_KEYS).clone())
    return out


def test_channel_table_gives_back_the_plain_buffers_transitions_and_samples():
    cfg = _cfg("hop=2", "ris_elements=4", "users=2", "antennas=2", "budget.episode_steps=5", "agent.buffer_size=13",
               "agent.batch_size=7")
    env = make_env(cfg, batch_size=3, device=torch.device("cpu"))
    env.set_seed(0)
    start = channel_table_layout(env)
    assert start == 2 * (2 * 2 + 2 * 4)  # prev action F (M x K) and theta_1, theta_2 come first
    table = make_replay_buffer(cfg, env, torch.device("cpu"))
    assert isinstance(table, ChannelTableReplay) and table.rows == 3 + 2 * 3
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(13), batch_size=7)
    for data in _rollout(env, 23):  # 69 transitions into 13 slots: wrapped many times, 4+ episodes
        table.extend(data)
        plain.extend(data)
    assert len(table) == len(plain) == 13
    for seed in range(3):
        torch.manual_seed(seed)
        want = plain.sample()
        torch.manual_seed(seed)
        got = table.sample()
        for key in REPLAY_KEYS:
            assert torch.equal(got.get(key), want.get(key)), key
    # the memory it saves: per transition the two prev-action heads instead of two full observations
    full = int(env.observation_spec["observation"].shape[-1])
    assert table.buffer[:].get("obs_head").shape[-1] == start < full


def test_layouts_without_static_channel_features_use_the_plain_buffer():
    for extra in (["env.observation=cascaded"], ["env.normalization=vecnorm"], ["agent.replay_channel_table=false"]):
        cfg = _cfg("scenario=iid", "hop=1", *extra)
        env = make_env(cfg, batch_size=3, device=torch.device("cpu"))
        assert isinstance(make_replay_buffer(cfg, env, torch.device("cpu")), TensorDictReplayBuffer), extra
