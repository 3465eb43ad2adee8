"""What a training loop carries and what a checkpoint stores of it (a diverged run raises TrainingDiverged)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch

from ..evaluation.policy import BestTracker
from ..rundir import FAILED_NAME, TrainingDiverged  # noqa: F401  (re-exported: what a diverged run raises)


@dataclass
class RunState:
    """Counters and the best actions of a run; ``state_dict()`` is what resume needs besides the learner.

    ``reward_sum`` accumulates the mean reward of every env step (the paper's running average, eq.
    Prob:Stepsize1, is ``reward_sum / step``); ``best`` the best feasible action reached per env."""

    best: BestTracker
    step: int = 0
    episode: int = 0
    frames: int = 0
    reward_sum: float = 0.0
    whitened: bool = False  # input whitening fitted (on the first collected batch)
    episode_reward_sum: float = 0.0  # this episode's so far (metrics.csv's episode_average_reward)
    episode_steps: int = 0
    last_losses: dict = field(default_factory=dict)  # the latest update's (logged until the next update)

    @classmethod
    def start(cls, num_envs: int, device) -> "RunState":
        return cls(BestTracker.empty(num_envs, device))

    def state_dict(self) -> dict:
        return {"counters": {"step": self.step, "episode": self.episode, "frames": self.frames,
                             "reward_sum": self.reward_sum, "episode_reward_sum": self.episode_reward_sum,
                             "episode_steps": self.episode_steps,
                             "last_losses": {k: float(v) for k, v in self.last_losses.items()}},
                "best": self.best.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        c = state["counters"]
        self.step, self.episode, self.frames = int(c["step"]), int(c["episode"]), int(c["frames"])
        self.reward_sum = float(c["reward_sum"])
        self.episode_reward_sum = float(c.get("episode_reward_sum", 0.0))
        self.episode_steps = int(c.get("episode_steps", 0))
        self.last_losses = dict(c.get("last_losses", {}))
        self.best = BestTracker.from_state(state["best"])
        self.whitened = True

    def add_reward(self, reward: float) -> None:
        """Count one env step's mean reward (run and episode sums)."""
        self.reward_sum += reward
        self.episode_reward_sum += reward
        self.episode_steps += 1

    @property
    def episode_average_reward(self) -> float:
        return self.episode_reward_sum / max(self.episode_steps, 1)

    def end_episode(self) -> None:
        self.episode_reward_sum, self.episode_steps = 0.0, 0

    @property
    def average_reward(self) -> float | None:
        return self.reward_sum / self.step if self.step else None


@dataclass
class TrainContext:
    """Everything a registered trainer receives (see :mod:`ris_thz.training.registry`)."""

    cfg: Any  # the effective TrainConfig (DictConfig)
    env: Any  # the TransformedEnv (heldout: fresh channels; online: the evaluation set)
    learner: Any
    state: RunState
    logger: Any  # ris_thz.logger.MetricsLogger
    save: Callable[[], None]  # write checkpoint.pt now (atomic)
    device: torch.device
    label: str
    resumed: bool = False
    progress: bool = True
    extra: dict = field(default_factory=dict)
    resume_state: dict | None = None  # the checkpoint a resumed run continues from (the trainer restores its part)
    trainer_state: Callable[[], dict] | None = None  # set by a trainer: its part of every checkpoint

    @property
    def total_steps(self) -> int:
        return int(self.cfg.budget.episodes) * int(self.cfg.budget.episode_steps)

