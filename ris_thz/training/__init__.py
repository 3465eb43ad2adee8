"""Training: the agent registry, the run (config -> env -> learner -> trainer -> checkpoint -> evaluation) and
the registered trainers. ``python -m ris_thz.train`` is a thin Hydra entry point over :func:`run`.

Built-in agents: ``ddpg`` (:mod:`.ddpg`), ``sumrate`` (:mod:`.sumrate`, critic-free on the exact sum rate).
"""

from . import ddpg  # noqa: F401  (registers "ddpg")
from . import td3  # noqa: F401  (registers "td3")
from . import sumrate  # noqa: F401  (registers "sumrate")
from .policy import evaluate_policy, load_policy
from .registry import AgentSpec, available_agents, get_agent, register_agent
from .run import run
from .state import RunState, TrainContext

__all__ = ["AgentSpec", "RunState", "TrainContext", "available_agents", "evaluate_policy", "get_agent",
           "load_policy", "register_agent", "run"]
