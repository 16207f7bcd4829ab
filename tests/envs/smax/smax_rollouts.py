"""Whole-batch SMAX rollouts for the statistics tests: every env of a batch played to its end by
heuristic or uniformly random allies against the env's heuristic enemy."""
from __future__ import annotations

import numpy as np

from envs.smax.heuristic_enemy import HeuristicPolicy
from envs.smax.smax_env import SMAXEnv

STOP = 4


def play_out(env: SMAXEnv, ally_policy: str, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(won [B], return [B], length [B]) of one episode per env of ``env`` from ``reset(seed)``;
    ``ally_policy`` "heuristic" (closest, a move onto an unavailable action becomes stop) or
    "random" (uniform over the avail mask), drawn from ``default_rng(seed + 1)``."""
    env.reset(seed)
    rng = np.random.default_rng(seed + 1)
    allies = HeuristicPolicy(env.world, team=0)
    ps = allies.initial_state(env.batch_size)
    returns = np.zeros(env.batch_size)
    lengths = np.zeros(env.batch_size, dtype=int)
    ended = np.zeros(env.batch_size, dtype=bool)
    while not ended.all():
        avail = env.get_avail_actions()
        if ally_policy == "heuristic":
            actions, ps = allies(env.get_obs(), ps, rng)
            actions = np.where(np.take_along_axis(avail, actions[..., None], -1)[..., 0] == 1, actions, STOP)
        else:
            actions = (rng.random(avail.shape) * avail).argmax(-1)
        reward, terminated, info = env.step(actions)
        returns += reward
        lengths += ~ended
        ended |= terminated
    return info["won"], returns, lengths
