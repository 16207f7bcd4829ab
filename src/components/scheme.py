"""The EpisodeBatch fields every run stores."""
from __future__ import annotations

from typing import Any

import torch

from components.storage import observation_codec
from components.transforms import OneHot


def build_scheme(env_info: dict[str, Any], extra: dict[str, dict], obs_dtype: str = "float32") -> tuple[dict, dict, dict]:
    """The EpisodeBatch fields every run stores (plus the controller's ``extra`` fields);
    the replay buffer keeps observations as ``obs_dtype`` (config key ``buffer_obs_dtype``)."""
    obs_storage = observation_codec(obs_dtype, env_info.get("obs_bound"))
    scheme = {
        "state": {"vshape": (env_info["state_shape"],)},
        "obs": {"vshape": (env_info["obs_shape"],), "group": "agents", "storage": obs_storage},
        "actions": {"vshape": (1,), "group": "agents", "dtype": torch.long},
        "avail_actions": {"vshape": (env_info["n_actions"],), "group": "agents", "dtype": torch.uint8},
        "reward": {"vshape": (1,)},
        "terminated": {"vshape": (1,), "dtype": torch.uint8},
        **extra,
    }
    groups = {"agents": env_info["n_agents"]}
    preprocess = {"actions": ("actions_onehot", [OneHot(out_dim=env_info["n_actions"])])}
    return scheme, groups, preprocess
