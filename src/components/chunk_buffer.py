"""ChunkReplayBuffer: JaxMARL's replay unit, fixed-length chunks of each env's stream of episodes."""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from components.episode_buffer import EpisodeBatch, ReplayBuffer

# The field that marks the first slot of every episode; controllers reset the agents' hidden
# state (and the previous-action input) there when they run over a whole row.
EPISODE_START = "episode_start"


class ChunkReplayBuffer(ReplayBuffer):
    """A ring buffer of ``buffer_size`` chunks of ``chunk_length`` time slots (plus one).

    Each of the runner's ``n_streams`` training envs plays its episodes back to back. Per stream,
    every episode contributes its slots in order: its transitions, then its final slot (final
    obs/state/avail_actions, ``filled = 0``), so a transition's next slot is always its own
    episode's, also where the next episode starts mid-row. The stream is cut into rows of
    ``chunk_length + 1`` slots: chunk k holds the stream's slots [k L, (k + 1) L], so consecutive
    chunks share one slot. A learner trains on slots [0, L) of a row (``filled[:, :-1]``) and
    reads slot L only as the next slot of slot L - 1; the shared slot is trained in the next
    chunk. ``episode_start [rows, L + 1, 1]`` is 1 at the first slot of every episode. A chunk
    that begins inside an episode starts from a zero hidden state, as JaxMARL's learner does.

    What a stream holds beyond its last full chunk (< L + 1 slots) waits in ``pending`` until
    later episodes complete the chunk; checkpoints save it, so a resumed run cuts the same chunks.
    """

    def __init__(
        self,
        scheme: dict[str, dict[str, Any]],
        groups: dict[str, int],
        buffer_size: int,
        chunk_length: int,
        episode_limit: int,
        n_streams: int,
        preprocess: dict[str, tuple[str, list]] | None = None,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ):
        if chunk_length < 1:
            raise ValueError(f"config key 'chunk_length': {chunk_length} must be >= 1")
        scheme = {**scheme, EPISODE_START: {"vshape": (1,), "dtype": torch.uint8}}
        super().__init__(scheme, groups, buffer_size, chunk_length + 1, preprocess, device, seed)
        self.chunk_length = chunk_length
        self.n_streams = n_streams
        # at most L slots wait after a cut, then one episode of at most episode_limit + 1 slots arrives
        capacity = chunk_length + episode_limit + 1
        self.pending = {field: torch.zeros((n_streams, capacity) + tuple(value.shape[2:]), dtype=value.dtype,
                                           device=value.device) for field, value in self.data.items()}
        self.pending_length = np.zeros(n_streams, dtype=np.int64)

    def insert_episode_batch(self, batch: EpisodeBatch) -> None:
        """Append episode b of ``batch`` to stream b (``batch_size == n_streams``) and store every
        chunk that completes."""
        if batch.batch_size != self.n_streams:
            raise ValueError(f"a chunk buffer of {self.n_streams} env streams got a batch of {batch.batch_size} episodes")
        if batch.max_seq_length > self.pending[EPISODE_START].shape[1] - self.chunk_length:
            raise ValueError(f"episodes of length {batch.max_seq_length} exceed the buffer's episode limit")
        encoded = {field: self.codecs[field].encode(field, value.to(self.device))
                   for field, value in self.stored_items(batch) if field != EPISODE_START}
        slots = batch["filled"][:, :, 0].sum(dim=1).cpu().numpy().astype(np.int64) + 1
        for b in range(self.n_streams):
            start, n = int(self.pending_length[b]), int(slots[b])
            for field, value in encoded.items():
                self.pending[field][b, start:start + n] = value[b, :n]
            self.pending[EPISODE_START][b, start:start + n] = 0
            self.pending[EPISODE_START][b, start] = 1
            self.pending_length[b] = start + n
            self._cut_chunks(b)

    def _cut_chunks(self, stream: int) -> None:
        """Move every complete chunk of ``stream`` into the ring, keeping its last slot pending."""
        rows = self.chunk_length + 1
        while self.pending_length[stream] >= rows:
            for field, value in self.pending.items():
                self.data[field][self.buffer_index] = value[stream, :rows]
                left = int(self.pending_length[stream]) - self.chunk_length
                value[stream, :left] = value[stream, self.chunk_length:self.chunk_length + left].clone()
            self.pending_length[stream] -= self.chunk_length
            self.buffer_index = (self.buffer_index + 1) % self.buffer_size
            self.episodes_in_buffer = min(self.episodes_in_buffer + 1, self.buffer_size)

    def sample(self, batch_size: int) -> EpisodeBatch:
        """``batch_size`` distinct chunks drawn uniformly from those stored, decoded, whole rows."""
        if not self.can_sample(batch_size):
            raise ValueError(f"cannot sample {batch_size} chunks from {self.episodes_in_buffer}")
        chosen = torch.as_tensor(self.rng.choice(self.episodes_in_buffer, size=batch_size, replace=False),
                                 device=self.device)
        return self._episodes(chosen, self.max_seq_length)

    def state_dict(self) -> dict[str, Any]:
        """ReplayBuffer's state plus each stream's pending slots."""
        state = super().state_dict()
        width = int(self.pending_length.max(initial=0))
        state["pending"] = {k: v[:, :width].clone() for k, v in self.pending.items()}
        state["pending_length"] = torch.as_tensor(self.pending_length)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "pending" not in state:
            raise ValueError("saved buffer holds whole episodes, this run stores chunks (buffer_unit differs "
                             "from the saved run's)")
        super().load_state_dict(state)
        lengths = np.asarray(state["pending_length"], dtype=np.int64)
        if lengths.shape != self.pending_length.shape:
            raise ValueError(f"saved buffer has {lengths.shape[0]} env streams, this run has {self.n_streams} "
                             "(batch_size_run differs from the saved run's)")
        for field, value in state["pending"].items():
            self.pending[field].zero_()
            self.pending[field][:, :value.shape[1]] = value.to(self.device)
        self.pending_length = lengths

    def __repr__(self) -> str:
        return (f"ChunkReplayBuffer({self.episodes_in_buffer}/{self.buffer_size} chunks of {self.chunk_length} slots, "
                f"fields={sorted(self.data)})")
