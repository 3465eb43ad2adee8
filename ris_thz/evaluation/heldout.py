"""The held-out channel set: one function draws it, one rule gives its seed.

Every scheme and every learner of a run is scored on the same channels. A training run's set uses the seed
``seed + budget.eval_seed_offset`` (:func:`heldout_seed`), a stream that training never draws from.
"""

from __future__ import annotations

import torch

from ..channel import Channels, make_generator, sample_channels
from ..channel.config import ScenarioConfig, as_scenario_config


def heldout_channels(scenario: ScenarioConfig, num_channels: int, seed: int, device) -> Channels:
    """``num_channels`` seeded realisations: the same seed gives the same channels for every scheme and run."""
    return sample_channels(scenario, int(num_channels), generator=make_generator(int(seed), device), device=device)


def heldout_seed(cfg) -> int:
    """Seed of a training config's held-out set: ``seed + budget.eval_seed_offset``."""
    return int(cfg.seed) + int(cfg.budget.eval_seed_offset)


def heldout_set(cfg, device: torch.device) -> tuple[Channels, int]:
    """(channels, seed) of a training config: ``budget.eval_channels`` draws with :func:`heldout_seed`."""
    seed = heldout_seed(cfg)
    return heldout_channels(as_scenario_config(cfg.scenario), int(cfg.budget.eval_channels), seed, device), seed
