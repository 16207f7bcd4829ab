"""EpisodeBatch (padded episodes as named tensors) and the ReplayBuffer that stores them.

A scheme maps a field name to ``{"vshape": tuple, "dtype": torch.dtype, "group": "agents"}``
(group optional). A field is stored as ``[batch, max_seq_length, (n_agents,) *vshape]``.
The field ``filled [batch, T, 1]`` (added automatically) is 1 at every time step where an
action was taken, i.e. at the transitions; the slot after an episode's last transition holds
its final obs/state/avail_actions with ``filled = 0``. A ReplayBuffer does not store the
fields whose entry has ``rebuilt_by`` (obs and state with ``buffer_obs_dtype: units``): it
stores the env's snapshot fields (entries marked ``unit_snapshot``) and rebuilds them from
those when a batch is read (components/rebuilt.py).
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from components.rebuilt import rebuild_fields, rebuilders
from components.storage import field_codec


def full_scheme(scheme: dict[str, dict[str, Any]], preprocess: dict[str, tuple[str, list]]) -> dict[str, dict[str, Any]]:
    """``scheme`` plus the fields its preprocess transforms produce and ``filled``."""
    full = dict(scheme)
    for field, (new_field, transforms) in preprocess.items():
        vshape, dtype = scheme[field]["vshape"], scheme[field].get("dtype", torch.float32)
        for transform in transforms:
            vshape, dtype = transform.infer_output_info(vshape, dtype)
        full[new_field] = {"vshape": vshape, "dtype": dtype, "group": scheme[field].get("group")}
    full["filled"] = {"vshape": (1,), "dtype": torch.uint8}
    return full


def stored_scheme(scheme: dict[str, dict[str, Any]], preprocess: dict[str, tuple[str, list]]) -> dict[str, dict[str, Any]]:
    """The fields a ReplayBuffer keeps: the full scheme less the ones the preprocess transforms
    derive (``actions_onehot``) and the ``rebuilt_by`` ones, which are recomputed from their
    sources when a batch is read."""
    derived = {new_field for new_field, _ in preprocess.values()}
    return {field: info for field, info in full_scheme(scheme, preprocess).items()
            if field not in derived and not info.get("rebuilt_by")}


def field_shapes(scheme: dict[str, dict[str, Any]], groups: dict[str, int], batch_size: int,
                 max_seq_length: int) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
    """Tensor shape ``[batch, T, (group size,) *vshape]`` and dtype of every field of a full scheme."""
    shapes = {}
    for field, info in scheme.items():
        shape = (batch_size, max_seq_length)
        if info.get("group"):
            shape += (groups[info["group"]],)
        shapes[field] = (shape + tuple(info["vshape"]), info.get("dtype", torch.float32))
    return shapes


def storage_bytes(scheme: dict[str, dict[str, Any]], groups: dict[str, int], preprocess: dict[str, tuple[str, list]],
                  batch_size: int, max_seq_length: int) -> int:
    """Bytes that a ReplayBuffer of this scheme and size allocates (fields in their stored dtypes)."""
    stored = stored_scheme(scheme, preprocess)
    shapes = field_shapes(stored, groups, batch_size, max_seq_length)
    return sum(int(np.prod(shape)) * field_codec(stored[field]).stored.itemsize for field, (shape, _) in shapes.items())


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
        self.scheme = scheme
        self.groups = groups
        self.batch_size = batch_size
        self.max_seq_length = max_seq_length
        self.preprocess = preprocess or {}
        self.device = torch.device(device)
        self._numpy_views: dict[str, tuple[torch.Tensor, np.ndarray]] = {}
        if data is not None:
            self.data = data
            return
        self.scheme = full_scheme(scheme, self.preprocess)
        self.data = {
            field: torch.zeros(shape, dtype=dtype, device=self.device)
            for field, (shape, dtype) in field_shapes(self.scheme, groups, batch_size, max_seq_length).items()
        }

    def update(self, data: dict[str, Any], bs: slice | np.ndarray = slice(None), ts: int | slice = slice(None)) -> None:
        """Write arrays into ``[bs, ts]`` of the named fields (applying preprocess transforms).

        On the CPU the write goes through numpy views of the tensors (same storage): a torch
        indexed assignment's dispatch costs an order of magnitude more than numpy's, and the
        runner writes every field every step (docs/performance.md).
        """
        index = (bs, ts)
        for field, value in data.items():
            if field not in self.data:
                raise KeyError(f"field '{field}' is not in the batch scheme {sorted(self.data)}")
            if self.device.type == "cpu":
                view = self._numpy_view(field)
                view[index] = np.asarray(value.numpy(force=True) if isinstance(value, torch.Tensor) else value).reshape(view[index].shape)
            else:
                target = self.data[field]
                target[index] = torch.as_tensor(value, device=self.device).to(target.dtype).reshape(target[index].shape)
            if field in self.preprocess:
                self._apply_preprocess(field, index)

    def _apply_preprocess(self, field: str, index: tuple) -> None:
        new_field, transforms = self.preprocess[field]
        if self.device.type == "cpu":
            out = self._numpy_view(field)[index]
            for transform in transforms:
                out = transform.transform_array(out)
            self._numpy_view(new_field)[index] = out
            return
        out = self.data[field][index]
        for transform in transforms:
            out = transform.transform(out)
        self.data[new_field][index] = out.to(self.data[new_field].dtype)

    def _numpy_view(self, field: str) -> np.ndarray:
        """A numpy array sharing the storage of ``data[field]`` (rebuilt if the tensor was replaced)."""
        tensor = self.data[field]
        cached = self._numpy_views.get(field)
        if cached is None or cached[0] is not tensor:
            cached = self._numpy_views[field] = (tensor, tensor.numpy())
        return cached[1]

    def __getitem__(self, item: str | int | slice | np.ndarray | list) -> Any:
        """A field by name, or a sub-batch of episodes by index/slice (a view of a slice's
        storage, a copy for index arrays)."""
        if isinstance(item, str):
            return self.data[item]
        if isinstance(item, int):
            item = slice(item, item + 1)
        return self._episodes(item, self.max_seq_length)

    def _episodes(self, index: slice | np.ndarray | list | torch.Tensor, length: int) -> "EpisodeBatch":
        """Episodes ``index``, their first ``length`` slots, as a batch (fields through ``_read``)."""
        data = {k: self._read(k, v[index, :length]) for k, v in self.data.items()}
        size = next(iter(data.values())).shape[0]
        return EpisodeBatch(self.scheme, self.groups, size, length, data=data,
                            preprocess=self.preprocess, device=self.device)

    def _read(self, field: str, stored: torch.Tensor) -> torch.Tensor:
        """A field's slice as the scheme's dtype: stored as such here (ReplayBuffer decodes)."""
        return stored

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
    """A ring buffer of ``buffer_size`` episodes with uniform sampling from its own RNG.

    Fields are held in their compact stored form (components/storage.py: int16 integers,
    uint8 masks, observations as their scheme entry's ``storage`` says); the preprocess fields
    (``actions_onehot``) and the ``rebuilt_by`` ones (obs and state rebuilt from a unit
    snapshot) are not stored but recomputed from their sources when a batch is read;
    ``sample`` and episode indexing decode to the scheme dtypes, ``buffer["field"]`` is the
    stored tensor itself.
    """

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
        stored = stored_scheme(scheme, preprocess or {})
        self.codecs = {field: field_codec(info) for field, info in stored.items()}
        data = {
            field: torch.zeros(shape, dtype=self.codecs[field].stored, device=device)
            for field, (shape, _) in field_shapes(stored, groups, buffer_size, max_seq_length).items()
        }
        super().__init__(full_scheme(scheme, preprocess or {}), groups, buffer_size, max_seq_length, data=data,
                         preprocess=preprocess, device=device)
        self.rebuilders = rebuilders(self.scheme)
        self.buffer_size = buffer_size
        self.buffer_index = 0
        self.episodes_in_buffer = 0
        self.rng = np.random.default_rng(seed)

    def insert_episode_batch(self, batch: EpisodeBatch) -> None:
        """Encode the episodes of ``batch`` and copy them in, overwriting the oldest when full."""
        n = batch.batch_size
        if n > self.buffer_size:
            raise ValueError(f"cannot insert {n} episodes into a buffer of {self.buffer_size}")
        if batch.max_seq_length > self.max_seq_length:
            raise ValueError(f"episodes of length {batch.max_seq_length} exceed buffer length {self.max_seq_length}")
        slots = (self.buffer_index + np.arange(n)) % self.buffer_size
        index = torch.as_tensor(slots, device=self.device)
        length = batch.max_seq_length
        for field, value in self.stored_items(batch):
            dest = self.data[field]
            dest[index, :length] = self.codecs[field].encode(field, value.to(self.device))
            if length < self.max_seq_length:
                dest[index, length:] = 0
        self.buffer_index = int((self.buffer_index + n) % self.buffer_size)
        self.episodes_in_buffer = min(self.episodes_in_buffer + n, self.buffer_size)

    def stored_items(self, batch: EpisodeBatch) -> list[tuple[str, torch.Tensor]]:
        """The fields of ``batch`` this buffer keeps (not the derived ones), with their values."""
        return [(field, value) for field, value in batch.data.items() if field in self.data]

    def _read(self, field: str, stored: torch.Tensor) -> torch.Tensor:
        return self.codecs[field].decode(stored)

    def _episodes(self, index: slice | np.ndarray | list | torch.Tensor, length: int) -> EpisodeBatch:
        """Decoded episodes, with the derived fields recomputed from their decoded sources at the
        slots that hold a transition and zero elsewhere, as in the runner's batch (its sources,
        the actions, are written only at transitions), and the rebuilt fields rebuilt at every
        slot from the snapshot stored there."""
        batch = super()._episodes(index, length)
        for field, (new_field, transforms) in self.preprocess.items():
            value = batch.data[field]
            for transform in transforms:
                value = transform.transform(value)
            filled = batch.data["filled"].to(value.dtype)
            batch.data[new_field] = value * filled.view(*filled.shape[:2], *[1] * (value.dim() - 2))
        for rebuilder in self.rebuilders:
            batch.data.update(rebuild_fields(rebuilder, batch.data, self.device))
        return batch

    def can_sample(self, batch_size: int) -> bool:
        return self.episodes_in_buffer >= batch_size

    def sample(self, batch_size: int) -> EpisodeBatch:
        """``batch_size`` distinct episodes drawn uniformly from those stored, decoded and cut to
        the slots they use (``max_t_filled`` of the sample), so nothing past them is decoded."""
        if not self.can_sample(batch_size):
            raise ValueError(f"cannot sample {batch_size} episodes from {self.episodes_in_buffer}")
        chosen = torch.as_tensor(self.rng.choice(self.episodes_in_buffer, size=batch_size, replace=False), device=self.device)
        length = int(self.data["filled"][chosen, :, 0].sum(1).max().item()) + 1
        return self._episodes(chosen, length)

    def state_dict(self) -> dict[str, Any]:
        """Stored episodes (only the filled slots), ring position and sampling RNG state."""
        n = self.episodes_in_buffer
        return {
            "data": {k: v[:n].clone() for k, v in self.data.items()},
            "buffer_index": self.buffer_index,
            "episodes_in_buffer": n,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = state["episodes_in_buffer"]
        if n > self.buffer_size:
            raise ValueError(f"saved buffer holds {n} episodes, more than buffer_size {self.buffer_size}")
        derived = {new_field for new_field, _ in self.preprocess.values()}
        for field in state["data"]:
            if self.scheme.get(field, {}).get("rebuilt_by"):
                raise ValueError(f"saved buffer stores field '{field}', which this run rebuilds from the env's "
                                 "unit snapshot (buffer_obs_dtype differs from the saved run's)")
        for field in self.data:
            if field not in state["data"]:
                raise ValueError(f"saved buffer has no field '{field}', which this run stores (the saved run's "
                                 "buffer_obs_dtype or controller differs)")
        for field, value in state["data"].items():
            if field in derived:
                continue  # checkpoints written before derived fields were recomputed on reading
            if field not in self.data:
                raise KeyError(f"saved buffer field '{field}' is not in this run's scheme {sorted(self.data)}")
            if value.shape[1:] != self.data[field].shape[1:]:
                raise ValueError(
                    f"saved buffer field '{field}' has shape {tuple(value.shape[1:])} per episode, "
                    f"this run expects {tuple(self.data[field].shape[1:])}"
                )
            if value.dtype != self.data[field].dtype:
                raise ValueError(
                    f"saved buffer field '{field}' is stored as {value.dtype}, this run stores it as "
                    f"{self.data[field].dtype} (buffer_obs_dtype differs from the saved run's)"
                )
            self.data[field][:n] = value.to(self.device)
        self.buffer_index = state["buffer_index"]
        self.episodes_in_buffer = n
        self.rng.bit_generator.state = state["rng"]

    def __repr__(self) -> str:
        return f"ReplayBuffer({self.episodes_in_buffer}/{self.buffer_size} episodes, fields={sorted(self.data)})"
