"""Numpy port of JaxMARL's SMAX (jaxmarl 0.2.0 semantics, or 0.0.2's with ``jaxmarl_version="0.0.2"``):
world core, heuristic, training env.

Rendering (``envs.smax.render``) imports matplotlib and is left out of this namespace.
"""
from envs.smax.heuristic_enemy import HeuristicPolicy, HeuristicPolicyState
from envs.smax.scenarios import (
    SCENARIOS,
    UNIT_TYPE_NAMES,
    UNIT_TYPE_SHORT,
    UNIT_TYPE_STATS,
    Scenario,
    map_name_to_scenario,
)
from envs.smax.smax_env import SMAXEnv
from envs.smax.state import SMAXState
from envs.smax.streams import EnvStreams
from envs.smax.world import SMAXWorld

__all__ = [
    "SCENARIOS",
    "UNIT_TYPE_NAMES",
    "UNIT_TYPE_SHORT",
    "UNIT_TYPE_STATS",
    "EnvStreams",
    "HeuristicPolicy",
    "HeuristicPolicyState",
    "Scenario",
    "SMAXEnv",
    "SMAXState",
    "SMAXWorld",
    "map_name_to_scenario",
]
