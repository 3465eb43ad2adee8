"""What a checkpoint stores besides the learner so that a resumed run continues exactly where it stopped.

A run killed at any step and resumed from its last checkpoint gives the same ``metrics.csv`` values (timing
columns aside) and ``summary.json`` as an uninterrupted run with the same seed (``tests/training/test_resume.py``).
That needs, beyond the learner, counters and the global torch RNG (``ris_thz.training.run.checkpoint``):

* the env's run state (:meth:`ris_thz.envs.RISEnv.run_state`: its generator, the channels it serves, the previous
  action, step counters) and its transforms' state (whitening statistics);
* for the off-policy loop, the collector's carrier (the observation the next action is computed from, the OU
  noise state) and the replay buffer (``replay.pt`` beside ``checkpoint.pt``, written first). A buffer larger
  than ``budget.checkpoint_replay_max_gib`` (default 1 GiB; 0 = never) is not saved, and a run resumed from
  that checkpoint starts with an empty buffer: a warning says it is not an exact continuation.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

REPLAY_NAME = "replay.pt"


def env_state(env) -> dict:
    """The env's part of a checkpoint: the base env's run state and the transforms' state dict."""
    transform = getattr(env, "transform", None)
    return {"base": env.base_env.run_state(),
            "transform": dict(transform.state_dict()) if transform is not None else {}}


def load_env_state(env, state: dict) -> None:
    env.base_env.load_run_state(state["base"])
    transform = getattr(env, "transform", None)
    if transform is not None and state.get("transform"):
        transform.load_state_dict(state["transform"])


def carrier_state(collector) -> dict:
    """The collector's carrier (the next step's input, as torchrl names it) as plain tensors."""
    return collector._carrier.to_dict()


def load_carrier(collector, state: dict) -> None:
    carrier = collector._carrier
    state = {k: v for k, v in state.items() if k != "collector"}  # torchrl's trajectory ids (older checkpoints)
    carrier.update(TensorDict.from_dict(state, batch_size=carrier.batch_size).to(carrier.device))


def replay_bytes(replay) -> int:
    """Bytes of the replay buffer's stored transitions (and channel table)."""
    from .replay import stored_bytes

    return replay.nbytes() if hasattr(replay, "nbytes") else stored_bytes(replay)


def replay_state(replay, max_gib: float) -> dict | None:
    """The replay buffer's content in storage order and its writer position (a
    :class:`~ris_thz.training.replay.ChannelTableReplay` adds its channel table); None above ``max_gib`` (then
    a resumed run refills an empty buffer). A full buffer is saved from its storage without a copy."""
    if max_gib <= 0 or replay_bytes(replay) > max_gib * 2**30:
        return None
    buffer = getattr(replay, "buffer", replay)
    n = len(buffer)
    data = {}
    if n:
        stored = buffer._storage._storage.exclude("index")
        data = (stored if n == len(stored) else stored[:n].clone()).to_dict()
    state = {"len": n, "data": data, "cursor": int(buffer._writer._cursor),
             "write_count": int(buffer._writer._write_count)}
    if hasattr(replay, "extra_state"):
        state["extra"] = replay.extra_state()
    return state


def load_replay(replay, state: dict) -> None:
    """Refill an empty ``replay`` with :func:`replay_state`'s content: item i lands at storage index i."""
    buffer = getattr(replay, "buffer", replay)
    n = int(state["len"])
    if n:
        buffer.extend(TensorDict.from_dict(state["data"], batch_size=[n]))
    buffer._writer._cursor = int(state["cursor"])
    buffer._writer._write_count = int(state["write_count"])
    if "extra" in state:
        replay.load_extra_state(state["extra"])


def rng_state(device: torch.device) -> dict:
    """The global torch RNG (exploration noise, replay sampling, random frames), CUDA's too on a GPU."""
    state = {"torch_rng": torch.get_rng_state()}
    if device.type == "cuda":
        state["cuda_rng"] = torch.cuda.get_rng_state(device)
    return state


def load_rng_state(checkpoint: dict, device: torch.device) -> None:
    torch.set_rng_state(checkpoint["torch_rng"])
    if device.type == "cuda" and "cuda_rng" in checkpoint:
        torch.cuda.set_rng_state(checkpoint["cuda_rng"], device)
