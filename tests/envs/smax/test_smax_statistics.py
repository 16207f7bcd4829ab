"""Statistics of 3m against the reference figures of jaxmarl 0.2.0 (spec section 10).

Reference, 512 episodes of HeuristicEnemySMAX with default kwargs:
  heuristic allies (closest): win 0.541, return 1.458 (sd 0.593), mean length 13.9 (10-18);
  uniform random allies over avail: win 0.000, return 0.176 (sd 0.091), mean length 17.8 (11-56).
We run 2048 episodes with a fixed seed; the tolerances are about 3.4 reference standard errors
(binomial 0.022 for the win rate at 512 episodes, 0.026 for the heuristic return, 0.004 for
the random return), wide for our own sampling noise at 2048 episodes.
"""
from __future__ import annotations

import numpy as np
import pytest

from envs.smax.heuristic_enemy import HeuristicPolicy
from envs.smax.smax_env import SMAXEnv

EPISODES = 2048
STOP = 4


def rollout(ally_policy: str, seed: int):
    """(won [E], unscaled return [E], length [E]) of EPISODES 3m episodes."""
    env = SMAXEnv(batch_size=EPISODES, reward_scale=1.0)
    env.reset(seed)
    rng = np.random.default_rng(seed + 1)
    allies = HeuristicPolicy(env.world, team=0)
    ps = allies.initial_state(EPISODES)
    returns = np.zeros(EPISODES)
    lengths = np.zeros(EPISODES, dtype=int)
    ended = np.zeros(EPISODES, dtype=bool)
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


@pytest.fixture(scope="module")
def heuristic():
    return rollout("heuristic", seed=2024)


@pytest.fixture(scope="module")
def random_allies():
    return rollout("random", seed=2024)


def test_heuristic_vs_heuristic(heuristic):
    won, returns, lengths = heuristic
    assert abs(won.mean() - 0.541) < 0.075
    assert abs(returns.mean() - 1.458) < 0.09
    assert abs(returns.std() - 0.593) < 0.05
    assert abs(lengths.mean() - 13.9) < 0.3
    assert 9 <= lengths.min() and lengths.max() <= 20


def test_random_allies_never_win(random_allies):
    won, returns, lengths = random_allies
    assert won.mean() <= 0.002
    assert abs(returns.mean() - 0.176) < 0.014
    assert abs(returns.std() - 0.091) < 0.012
    assert abs(lengths.mean() - 17.8) < 0.8
    assert lengths.min() >= 9
