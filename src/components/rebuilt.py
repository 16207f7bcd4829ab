"""Batch fields a replay buffer does not store but rebuilds, when a batch is read, from the
env's unit snapshot stored in their place (``buffer_obs_dtype: units``, components.scheme).

A rebuilt field's scheme entry names its rebuilder (``rebuilt_by``: the env's
``UnitSnapshotRebuilder``, envs/multiagentenv.py); the buffer hands it every slot of the rows
read, flattened to one axis, so the env's kernel runs once per batch.
"""
from __future__ import annotations

from typing import Any

import torch


def rebuilders(scheme: dict[str, dict[str, Any]]) -> list[Any]:
    """The distinct rebuilders named by the ``rebuilt_by`` entries of ``scheme``."""
    found = {id(info["rebuilt_by"]): info["rebuilt_by"] for info in scheme.values() if info.get("rebuilt_by")}
    return list(found.values())


def rebuild_fields(rebuilder: Any, data: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    """The fields ``rebuilder`` makes from the snapshot fields of ``data`` (``[rows, T, *shape]``
    each, their scheme dtypes), as ``[rows, T, *shape]`` float32 tensors on ``device``."""
    lead = data[next(iter(rebuilder.fields))].shape[:2]
    snapshot = {field: data[field].reshape(lead.numel(), *data[field].shape[2:]).cpu().numpy()
                for field in rebuilder.fields}
    return {field: torch.from_numpy(value).reshape(*lead, *value.shape[1:]).to(device)
            for field, value in rebuilder.rebuild(snapshot).items()}
