"""The agent registry: ``agent=<preset>`` -> its ``algorithm`` -> (schema, builder, trainer).

A new learner is one :func:`register_agent` call (plus its dataclass in :mod:`ris_thz.agents.config` and a
YAML preset in ``conf/agent/``)::

    register_agent(AgentSpec("td3", TD3Config, build=build_td3, train=train_off_policy))

* ``build(env, cfg, device) -> Learner``: networks, losses, optimisers (anything with ``actor``,
  ``state_dict()`` / ``load_state_dict()``, ``lrs()`` / ``set_lrs()`` and ``num_updates``);
* ``train(ctx: TrainContext) -> dict``: the loop (its statistics: steps, updates, seconds).
Labels in summaries are ``<algorithm>_<mode>`` (``ddpg_heldout``, ``sumrate_online``, ...). The built-in
agents register when :mod:`ris_thz.training` is imported (which importing this module does first).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

_AGENTS: dict[str, "AgentSpec"] = {}


@dataclass(frozen=True)
class AgentSpec:
    name: str  # the registry key = agent.algorithm
    schema: type  # its dataclass (agents.config.AGENT_SCHEMAS[name])
    build: Callable[..., Any]  # (env, cfg, device) -> learner
    train: Callable[..., dict]  # (TrainContext) -> statistics
    description: str = ""


def register_agent(spec: AgentSpec) -> AgentSpec:
    if spec.name in _AGENTS:
        raise ValueError(f"agent: {spec.name!r} is already registered")
    _AGENTS[spec.name] = spec
    return spec


def get_agent(name: str) -> AgentSpec:
    if name not in _AGENTS:
        raise ValueError(f"agent.algorithm: unknown agent {name!r}; known agents: {', '.join(available_agents())}")
    return _AGENTS[name]


def available_agents() -> list[str]:
    return sorted(_AGENTS)
