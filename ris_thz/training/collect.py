"""The off-policy loop's collector: one env step of the B batched envs per iteration.

What ``torchrl.collectors.Collector(env, policy, frames_per_batch=B, init_random_frames=...)`` yields at one step
per batch -- uniform random actions (``env.rand_action``) for the first ``init_random_frames`` frames, then the
policy under ``ExplorationType.RANDOM``, then ``env.step_and_maybe_reset`` -- without what that generality costs
per step (device casts, trajectory ids, stacking a one-step rollout into a pre-allocated buffer): at one env and
the paper's sizes the Collector's own bookkeeping took about as long as the env step and the policy together.
The same calls in the same order draw the same random numbers, so a run's numbers do not change
(``tests/training/test_collect.py`` checks it against TorchRL's Collector step by step).

The env step itself is :func:`step_and_maybe_reset` where :func:`fast_step_ok` allows it: the base env's own
``_step``, the transforms' ``_step``, TorchRL's ``step_mdp`` key moves and its ``maybe_reset`` -- what
``EnvBase.step_and_maybe_reset`` does for this env -- without its generic wrapping (shape assertions, inverse
transforms that are identities here, done-key completion that finds every key present, partial-step handling):
at B = 1 that wrapping cost ~0.5 ms of a ~3 ms env step (thread CPU time).

The carrier (the next step's input, as TorchRL names it) is ``_carrier``, which a checkpoint stores
(:func:`ris_thz.training.resume.carrier_state`).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type


def fast_step_ok(env) -> bool:
    """True when :func:`step_and_maybe_reset` gives exactly ``env.step_and_maybe_reset``: a
    :class:`~ris_thz.envs.RISEnv` (its ``_step`` emits every done key in its spec's shape and reads only
    ``"action"``), optionally under a plain ``TransformedEnv`` whose transforms have no inverse keys, with no type
    checks, no native auto-reset and no compiled step."""
    from ..envs.ris_env import RISEnv  # noqa: PLC0415

    base = env.base_env if isinstance(env, TransformedEnv) else env
    if type(base) is not RISEnv or getattr(env, "run_type_checks", False) or getattr(base, "run_type_checks", False):
        return False
    for e in {id(env): env, id(base): base}.values():
        if e.__dict__.get("_torchrl_native_autoreset", False) or e.__dict__.get("_compiled_step_and_maybe_reset"):
            return False
    if isinstance(env, TransformedEnv):
        if type(env) is not TransformedEnv:  # a subclass may step differently
            return False
        transforms = list(getattr(env.transform, "transforms", [env.transform]))
        if any(list(t.in_keys_inv or []) or list(t.out_keys_inv or []) for t in transforms):
            return False
    return True


def step_and_maybe_reset(env, carrier: TensorDictBase) -> tuple[TensorDictBase, TensorDictBase]:
    """``env.step_and_maybe_reset(carrier)`` for an env that :func:`fast_step_ok` accepts: ``carrier`` gets its
    ``"next"`` (modified in place, as TorchRL does) and the next carrier comes from TorchRL's own ``step_mdp``,
    reset where done (``tests/training/test_collect.py`` compares both key by key, resets and RNG included)."""
    if "_step" in carrier.keys() or "next" in carrier.keys() or carrier.device != env.device:
        return env.step_and_maybe_reset(carrier)  # partial steps, a preset "next", a cast: TorchRL's own path
    if isinstance(env, TransformedEnv):
        inp = carrier.copy()  # what TransformedEnv._step hands the base env (the transforms' identity inverse)
        nxt = env.transform._step(inp, env.base_env._step(inp))
    else:
        nxt = env._step(carrier)
    carrier.set("next", nxt)
    carrier_ = env._step_mdp(carrier)
    if env._post_step_mdp_hooks is not None:
        carrier, carrier_ = env._post_step_mdp_hooks(carrier, carrier_)
    return carrier, env.maybe_reset(carrier_)


class StepCollector:
    """Iterates one collected env step ([B] tensordict with its ``"next"``) until ``total_frames`` frames."""

    def __init__(self, env, policy, *, total_frames: int, init_random_frames: int = 0):
        self.env, self.policy = env, policy
        self.total_frames, self.init_random_frames = int(total_frames), max(0, int(init_random_frames or 0))
        self.frames_per_batch = int(env.batch_size.numel())
        self._frames = 0
        self._fast = fast_step_ok(env)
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
        if self._fast:
            data, self._carrier = step_and_maybe_reset(self.env, carrier)
        else:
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
