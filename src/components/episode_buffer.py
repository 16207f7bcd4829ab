"""EpisodeBatch (padded episodes as named tensors) and the ReplayBuffer that stores them.

A scheme maps a field name to ``{"vshape": tuple, "dtype": torch.dtype, "group": "agents"}``
(group optional). A field is stored as ``[batch, max_seq_length, (n_agents,) *vshape]``.
The field ``filled [batch, T, 1]`` (added automatically) is 1 at every time step where an
action was taken, i.e. at the transitions; the slot after an episode's last transition holds
its final obs/state/avail_actions with ``filled = 0``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch


class EpisodeBatch:
    """``batch_size`` padded episodes of length ``max_seq_length``, one tensor per field."""

    def __init__(
        self,
        scheme: dict[str, dict[str, Any]],
        groups: dict[str, int],
        batch_size: int,
        max_seq_length: int,
        data: dict[str, torch.Tensor] | None = None,
        preprocess: dict[str, tuple[str, list]] | None = None,
        device: str | torch.device = "cpu",
    ):
        self.scheme = dict(scheme)
        self.groups = groups
        self.batch_size = batch_size
        self.max_seq_length = max_seq_length
        self.preprocess = preprocess or {}
        self.device = torch.device(device)
        if data is not None:
            self.data = data
            return
        for field, (new_field, transforms) in self.preprocess.items():
            vshape, dtype = self.scheme[field]["vshape"], self.scheme[field].get("dtype", torch.float32)
            for transform in transforms:
                vshape, dtype = transform.infer_output_info(vshape, dtype)
            self.scheme[new_field] = {"vshape": vshape, "dtype": dtype, "group": self.scheme[field].get("group")}
        self.scheme["filled"] = {"vshape": (1,), "dtype": torch.uint8}
        self.data = {}
        for field, info in self.scheme.items():
            shape = (batch_size, max_seq_length)
            if info.get("group"):
                shape += (groups[info["group"]],)
            shape += tuple(info["vshape"])
            self.data[field] = torch.zeros(shape, dtype=info.get("dtype", torch.float32), device=self.device)

    def update(self, data: dict[str, Any], bs: slice | np.ndarray = slice(None), ts: int | slice = slice(None)) -> None:
        """Write arrays into ``[bs, ts]`` of the named fields (applying preprocess transforms)."""
        for field, value in data.items():
            if field not in self.data:
                raise KeyError(f"field '{field}' is not in the batch scheme {sorted(self.data)}")
            target = self.data[field]
            tensor = torch.as_tensor(value, device=self.device).to(target.dtype)
            index = (bs, ts)
            view_shape = target[index].shape
            target[index] = tensor.reshape(view_shape)
            if field in self.preprocess:
                new_field, transforms = self.preprocess[field]
                out = target[index]
                for transform in transforms:
                    out = transform.transform(out)
                self.data[new_field][index] = out.to(self.data[new_field].dtype)

    def __getitem__(self, item: str | int | slice | np.ndarray | list) -> Any:
        """A field by name, or a sub-batch of episodes by index/slice (sharing no storage)."""
        if isinstance(item, str):
            return self.data[item]
        if isinstance(item, int):
            item = slice(item, item + 1)
        new_data = {k: v[item] for k, v in self.data.items()}
        size = next(iter(new_data.values())).shape[0]
        return EpisodeBatch(self.scheme, self.groups, size, self.max_seq_length, data=new_data,
                            preprocess=self.preprocess, device=self.device)

    def truncate(self, length: int) -> "EpisodeBatch":
        """The first ``length`` time steps of every episode."""
        data = {k: v[:, :length] for k, v in self.data.items()}
        return EpisodeBatch(self.scheme, self.groups, self.batch_size, length, data=data,
                            preprocess=self.preprocess, device=self.device)

    def max_t_filled(self) -> int:
        """Number of time slots needed to hold every transition plus the final observation."""
        return int(self.data["filled"][..., 0].sum(1).max().item()) + 1

    def to(self, device: str | torch.device) -> "EpisodeBatch":
        data = {k: v.to(device) for k, v in self.data.items()}
        return EpisodeBatch(self.scheme, self.groups, self.batch_size, self.max_seq_length, data=data,
                            preprocess=self.preprocess, device=device)

    def __repr__(self) -> str:
        return f"EpisodeBatch(batch_size={self.batch_size}, max_seq_length={self.max_seq_length}, fields={sorted(self.data)})"


class ReplayBuffer(EpisodeBatch):
    """A ring buffer of ``buffer_size`` episodes with uniform sampling from its own RNG."""

    def __init__(
        self,
        scheme: dict[str, dict[str, Any]],
        groups: dict[str, int],
        buffer_size: int,
        max_seq_length: int,
        preprocess: dict[str, tuple[str, list]] | None = None,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ):
        super().__init__(scheme, groups, buffer_size, max_seq_length, preprocess=preprocess, device=device)
        self.buffer_size = buffer_size
        self.buffer_index = 0
        self.episodes_in_buffer = 0
        self.rng = np.random.default_rng(seed)

    def insert_episode_batch(self, batch: EpisodeBatch) -> None:
        """Copy the episodes of ``batch`` in, overwriting the oldest when full."""
        n = batch.batch_size
        if n > self.buffer_size:
            raise ValueError(f"cannot insert {n} episodes into a buffer of {self.buffer_size}")
        if batch.max_seq_length > self.max_seq_length:
            raise ValueError(f"episodes of length {batch.max_seq_length} exceed buffer length {self.max_seq_length}")
        slots = (self.buffer_index + np.arange(n)) % self.buffer_size
        index = torch.as_tensor(slots, device=self.device)
        length = batch.max_seq_length
        for field, value in batch.data.items():
            dest = self.data[field]
            dest[index, :length] = value.to(self.device, dest.dtype)
            if length < self.max_seq_length:
                dest[index, length:] = 0
        self.buffer_index = int((self.buffer_index + n) % self.buffer_size)
        self.episodes_in_buffer = min(self.episodes_in_buffer + n, self.buffer_size)

    def can_sample(self, batch_size: int) -> bool:
        return self.episodes_in_buffer >= batch_size

    def sample(self, batch_size: int) -> EpisodeBatch:
        """``batch_size`` distinct episodes drawn uniformly from those stored."""
        if not self.can_sample(batch_size):
            raise ValueError(f"cannot sample {batch_size} episodes from {self.episodes_in_buffer}")
        chosen = self.rng.choice(self.episodes_in_buffer, size=batch_size, replace=False)
        return self[torch.as_tensor(chosen, device=self.device)]

    def __repr__(self) -> str:
        return f"ReplayBuffer({self.episodes_in_buffer}/{self.buffer_size} episodes, fields={sorted(self.data)})"
