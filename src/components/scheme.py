"""The EpisodeBatch fields every run stores."""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from components.storage import UNITS, observation_codec
from components.transforms import OneHot


def build_scheme(env_info: dict[str, Any], extra: dict[str, dict], obs_dtype: str = "float32") -> tuple[dict, dict, dict]:
    """The EpisodeBatch fields every run stores (plus the controller's ``extra`` fields);
    the replay buffer keeps observations as ``obs_dtype`` (config key ``buffer_obs_dtype``), or
    with ``units`` the env's unit snapshot in their place (``unit_snapshot_scheme``)."""
    scheme = {
        "state": {"vshape": (env_info["state_shape"],)},
        "obs": {"vshape": (env_info["obs_shape"],), "group": "agents"},
        "actions": {"vshape": (1,), "group": "agents", "dtype": torch.long},
        "avail_actions": {"vshape": (env_info["n_actions"],), "group": "agents", "dtype": torch.uint8},
        "reward": {"vshape": (1,)},
        "terminated": {"vshape": (1,), "dtype": torch.uint8},
        **extra,
    }
    if obs_dtype == UNITS:
        scheme = unit_snapshot_scheme(scheme, env_info)
    else:
        scheme["obs"]["storage"] = observation_codec(obs_dtype, env_info.get("obs_bound"))
    groups = {"agents": env_info["n_agents"]}
    preprocess = {"actions": ("actions_onehot", [OneHot(out_dim=env_info["n_actions"])])}
    return scheme, groups, preprocess


def unit_snapshot_scheme(scheme: dict[str, dict], env_info: dict[str, Any]) -> dict[str, dict]:
    """``scheme`` with the env's snapshot fields (marked ``unit_snapshot``: the runner writes them
    each step) and the fields they determine marked ``rebuilt_by`` the env's rebuilder (a replay
    buffer stores the snapshot, not them)."""
    rebuilder = env_info.get("unit_snapshot")
    if rebuilder is None:
        raise ValueError("buffer_obs_dtype 'units' needs an env whose get_env_info() offers a unit_snapshot "
                         "rebuilder (SMAX does; this env does not): use uint8, float16 or float32")
    out = dict(scheme)
    for field, shape in rebuilder.rebuilds.items():
        per_slot = tuple(out[field]["vshape"])
        if out[field].get("group"):
            per_slot = (env_info["n_" + out[field]["group"]],) + per_slot
        if per_slot != tuple(shape):
            raise ValueError(f"the env's unit_snapshot rebuilds '{field}' as {tuple(shape)} per slot, "
                             f"the scheme holds {per_slot}")
        out[field] = {**out[field], "rebuilt_by": rebuilder}
    for field, (shape, dtype) in rebuilder.fields.items():
        if field in out:
            raise ValueError(f"the env's unit_snapshot field '{field}' is already a batch field")
        out[field] = {"vshape": tuple(shape), "dtype": torch.from_numpy(np.zeros(0, dtype)).dtype, "unit_snapshot": True}
    return out
