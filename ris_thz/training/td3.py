"""TD3: its builder and registry entry; the loop is DDPG's (:func:`ris_thz.training.ddpg.train_ddpg`), which
drives :class:`ris_thz.agents.td3.TD3Agent` through the same interface (collect, replay, ``update``)."""

from __future__ import annotations

import torch
from omegaconf import OmegaConf

from ..agents.config import TD3Config
from ..agents.td3 import make_td3_agent
from .ddpg import train_ddpg
from .registry import AgentSpec, register_agent


def build_td3(env, cfg, device: torch.device):
    """Actor, twin critics, TD3Loss, target updater, exploration and optimisers for ``env``'s sizes."""
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    action_dim = int(env.action_spec.shape[-1])
    return make_td3_agent(obs_dim, action_dim, OmegaConf.to_object(cfg.agent), OmegaConf.to_object(cfg.network),
                          num_envs=int(env.batch_size[0]), device=device, env=env)


register_agent(AgentSpec("td3", TD3Config, build=build_td3, train=train_ddpg,
                         description="TD3: twin critics, target policy smoothing, delayed actor and target updates "
                                     "(DDPG's loop)"))
