"""The off-policy replay buffer, with the static channel part of the observation stored once per episode.

With ``env.observation=full`` and static channels the flat observation is ``[prev action | channels]`` and the
channel features (H_1 ... H_I, g, w: 9.8k floats at I = 2, N = 64; 14.6k at K = 32) are the same in every frame
of an episode, in the observation and the next observation alike. Storing them in every transition, twice,
made the 100 000-transition buffer ~8 GB at ``make train``'s sizes. :class:`ChannelTableReplay` stores per
transition only the prev-action parts, the action, the reward, the flags and an index into a ring of channel
rows (one row per env per episode); :meth:`~ChannelTableReplay.sample` rebuilds the same ``observation`` /
``("next", "observation")`` tensors bit for bit, and draws the same indices as the plain buffer from the same
RNG, so a run's numbers do not change (``tests/training/test_replay.py``).

The ring holds ``ceil(capacity / T) + 2 B`` rows: a transition leaves the buffer (FIFO, ``capacity / B`` env
steps) before its episode's row is reused (``capacity / T + 2 B`` rows = more than ``capacity / (B T) + 1``
episodes of B rows). Used when the layout allows it (:func:`channel_table_layout`), else the plain buffer.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from ..envs.transforms import feature_keys

REPLAY_KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"), ("next", "done"),
               ("next", "terminated"))
_SMALL_KEYS = ("action", ("next", "reward"), ("next", "done"), ("next", "terminated"))


def stored_bytes(buffer: TensorDictReplayBuffer) -> int:
    """Bytes of the transitions a TorchRL buffer holds (its first ``len`` storage rows)."""
    n = len(buffer)
    if not n:
        return 0
    return sum(t.element_size() * t[:n].numel() for t in buffer._storage._storage.values(True, True))


def channel_table_layout(env) -> int | None:
    """Where the static channel features start in the flat observation, or None when they are not static
    (``observation=cascaded`` mixes the phases in, ``gauss_markov`` channels move, ``vecnorm`` re-whitens every
    step, or the stored transform is not the env's flat observation)."""
    base = env.base_env
    cfg = base.cfg
    if cfg.observation != "full" or cfg.channel_process != "static" or cfg.normalization == "vecnorm":
        return None
    spec = base.observation_spec
    start = 0
    for key in feature_keys(base):
        if key[0] == "channels":
            break
        start += 2 * math.prod(spec[key].shape[1:-1])
    total = int(env.observation_spec["observation"].shape[-1])
    return start if 0 <= start < total else None


def make_replay_buffer(cfg, env, device: torch.device):
    """:class:`ChannelTableReplay` where :func:`channel_table_layout` allows it, else TorchRL's plain
    ``TensorDictReplayBuffer`` on a ``LazyTensorStorage`` (``agent.buffer_size`` transitions)."""
    capacity, batch = int(cfg.agent.buffer_size), int(cfg.agent.batch_size)
    start = channel_table_layout(env) if bool(cfg.agent.replay_channel_table) else None
    if start is None:
        return TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, device=device), batch_size=batch)
    return ChannelTableReplay(capacity, batch, channel_start=start, num_envs=int(env.batch_size[0]),
                              episode_steps=int(cfg.budget.episode_steps), device=device)


class ChannelTableReplay:
    """A replay buffer whose transitions point at a ring of per-episode channel rows (see the module doc).

    ``extend(data)`` takes one collected step of the B envs (flat [B], the keys of :data:`REPLAY_KEYS`);
    ``sample()`` returns ``batch_size`` transitions with full observations; ``len()`` counts transitions."""

    def __init__(self, capacity: int, batch_size: int, *, channel_start: int, num_envs: int, episode_steps: int,
                 device):
        self.buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, device=device),
                                             batch_size=batch_size)
        self.start, self.num_envs, self.device = int(channel_start), int(num_envs), torch.device(device)
        self.rows = -(-int(capacity) // max(1, int(episode_steps))) + 2 * self.num_envs
        self.table: torch.Tensor | None = None  # [rows, D_c], allocated at the first extend
        self.cursor = 0  # next ring row to write
        self.current = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)  # each env's row
        self.new_episode = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)

    def __len__(self) -> int:
        return len(self.buffer)

    def __getitem__(self, index) -> TensorDict:
        """Stored transitions as kept (action, reward, flags, prev-action heads, channel rows)."""
        return self.buffer[index]

    @property
    def batch_size(self) -> int:
        return self.buffer._batch_size

    def extend(self, data: TensorDictBase) -> None:
        obs = data.get("observation")
        if self.table is None:
            self.table = torch.empty(self.rows, obs.shape[-1] - self.start, dtype=obs.dtype, device=self.device)
        fresh = self.new_episode.nonzero().squeeze(-1)
        if fresh.numel():  # one new row per env that started an episode (its channels are new)
            rows = (self.cursor + torch.arange(fresh.numel(), device=self.device)) % self.rows
            self.table[rows] = obs[fresh, self.start:]
            self.current[fresh] = rows
            self.cursor = (self.cursor + int(fresh.numel())) % self.rows
        nxt = data.get("next")
        small = data.select(*_SMALL_KEYS)
        small.set("obs_head", obs[:, : self.start])
        small.set(("next", "obs_head"), nxt.get("observation")[:, : self.start])
        small.set("channel_row", self.current.clone())
        # the buffer's writer and sampler directly (what TensorDictReplayBuffer.extend / sample call, without
        # their per-call locks and index bookkeeping: a visible share of a 1-env step); the same rows, the same
        # RNG draw of the indices (tests/training/test_replay.py)
        self.buffer._writer.extend(small)
        self.new_episode = nxt.get("done").reshape(-1).to(self.device).clone()  # after done: reset channels

    def sample(self) -> TensorDict:
        storage = self.buffer._storage
        index, _ = self.buffer._sampler.sample(storage, self.buffer._batch_size)
        s = storage._storage[index]
        channels = self.table[s.get("channel_row")]
        out = s.select(*_SMALL_KEYS)
        out.set("observation", torch.cat([s.get("obs_head"), channels], -1))
        out.set(("next", "observation"), torch.cat([s.get(("next", "obs_head")), channels], -1))
        return out

    # ---- what a checkpoint stores (ris_thz.training.resume) -------------------------------------------------
    def nbytes(self) -> int:
        table = self.table.element_size() * self.table.numel() if self.table is not None else 0
        return stored_bytes(self.buffer) + table

    def extra_state(self) -> dict:
        return {"table": self.table, "cursor": self.cursor, "current": self.current,
                "new_episode": self.new_episode}

    def load_extra_state(self, state: dict) -> None:
        self.table = None if state["table"] is None else state["table"].to(self.device)
        self.cursor = int(state["cursor"])
        self.current = state["current"].to(self.device)
        self.new_episode = state["new_episode"].to(self.device)
