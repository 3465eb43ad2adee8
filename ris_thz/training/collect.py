"""The off-policy loop's collector: one env step of the B batched envs per iteration.

What ``torchrl.collectors.Collector(env, policy, frames_per_batch=B, init_random_frames=...)`` yields at one step
per batch -- uniform random actions (``env.rand_action``) for the first ``init_random_frames`` frames, then the
policy under ``ExplorationType.RANDOM``, then ``env.step_and_maybe_reset`` -- without what that generality costs
per step (device casts, trajectory ids, stacking a one-step rollout into a pre-allocated buffer): at one env and
the paper's sizes the Collector's own bookkeeping took about as long as the env step and the policy together.
The same calls in the same order draw the same random numbers, so a run's numbers do not change
(``tests/training/test_collect.py`` checks it against TorchRL's Collector step by step).

The carrier (the next step's input, as TorchRL names it) is ``_carrier``, which a checkpoint stores
(:func:`ris_thz.training.resume.carrier_state`).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


class StepCollector:
    """Iterates one collected env step ([B] tensordict with its ``"next"``) until ``total_frames`` frames."""

    def __init__(self, env, policy, *, total_frames: int, init_random_frames: int = 0):
        self.env, self.policy = env, policy
        self.total_frames, self.init_random_frames = int(total_frames), max(0, int(init_random_frames or 0))
        self.frames_per_batch = int(env.batch_size.numel())
        self._frames = 0
        with torch.no_grad():
            self._carrier = env.reset()
            # TorchRL's Collector calls the policy once at construction (on a copy, to find its output keys); its
            # exploration noise draw moves the global RNG, so this one does too: the same numbers follow
            policy(self._carrier.copy())

    @torch.no_grad()
    def step(self) -> TensorDictBase:
        """One env step: the carrier with its action and ``"next"`` (the carrier moves on to the next input)."""
        carrier = self._carrier
        if self._frames < self.init_random_frames:
            self.env.rand_action(carrier)
        else:
            with set_exploration_type(ExplorationType.RANDOM):
                out = self.policy(carrier)
            if out is not carrier:
                carrier.update(out)
        data, self._carrier = self.env.step_and_maybe_reset(carrier)
        self._frames += self.frames_per_batch
        private = [k for k in data.keys() if k.startswith("_")]  # the OU noise state: the carrier keeps it
        return data.exclude(*private) if private else data

    def __iter__(self) -> Iterator[TensorDictBase]:
        # no grad / exploration context across the yields: the caller's updates run in its own mode
        while self._frames < self.total_frames:
            yield self.step()

    def shutdown(self) -> None:
        """Close the env, as TorchRL's collector does at the end of collection."""
        if not self.env.is_closed:
            self.env.close()
