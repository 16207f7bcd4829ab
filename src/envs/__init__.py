"""Env registry: config name (``env`` key) -> factory ``(batch_size=B, **env_args) -> MultiAgentEnv``.

Factories import their module lazily so that using one env never imports another's dependencies.
"""
from __future__ import annotations

from typing import Callable

from envs.multiagentenv import MultiAgentEnv


def _smax(**kwargs) -> MultiAgentEnv:
    from envs.smax.smax_env import SMAXEnv

    return SMAXEnv(**kwargs)


def _mpe_spread(**kwargs) -> MultiAgentEnv:
    from envs.mpe import MPESpreadEnv

    return MPESpreadEnv(**kwargs)


def _mpe_tag_flee(**kwargs) -> MultiAgentEnv:
    from envs.mpe import MPETagEnv

    return MPETagEnv(**kwargs)


def _mpe_facmac_tag(**kwargs) -> MultiAgentEnv:
    from envs.mpe import MPEFacmacTagEnv

    return MPEFacmacTagEnv(**kwargs)


REGISTRY: dict[str, Callable[..., MultiAgentEnv]] = {
    "smax": _smax,
    "mpe_spread": _mpe_spread,
    "mpe_tag_flee": _mpe_tag_flee,
    "mpe_facmac_tag": _mpe_facmac_tag,
}
