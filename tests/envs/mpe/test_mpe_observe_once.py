"""ObserveOncePerWorldState: the MPE envs' observations are computed once per world state and
are always those of the current one."""
from __future__ import annotations

import numpy as np
import pytest

from envs.mpe import MPEFacmacTagEnv, MPESpreadEnv, MPETagEnv

ENVS = {
    "spread": lambda: MPESpreadEnv(batch_size=2, max_cycles=4),
    "tag_flee": lambda: MPETagEnv(batch_size=2, max_cycles=4),
    "facmac_tag_jaxmarl": lambda: MPEFacmacTagEnv(batch_size=2, variant="jaxmarl", max_cycles=4),
    "facmac_tag_facmac": lambda: MPEFacmacTagEnv(batch_size=2, variant="facmac", max_cycles=4),
}


def fresh_state(env) -> np.ndarray:
    """Every PettingZoo agent's observation, computed now from each env's world, cut to the env's
    state (the facmac Tag's holds the predators' only): [B, state]."""
    rows = []
    for e in env.envs:
        raw = e.unwrapped
        rows.append(np.concatenate([raw.scenario.observation(a, raw.world) for a in raw.world.agents]))
    return np.array(rows).astype(np.float32)[:, : env.state_shape]


@pytest.mark.parametrize("name", ENVS)
def test_observations_follow_the_world_after_every_reset_and_step(name):
    env = ENVS[name]()
    actions = np.random.default_rng(3).integers(0, 5, size=(4, 2, env.n_agents))
    for seed in (0, 1):
        env.reset(seed=seed)
        np.testing.assert_array_equal(env.get_state(), fresh_state(env))
        for a in actions:
            env.step(a)
            np.testing.assert_array_equal(env.get_state(), fresh_state(env))


@pytest.mark.parametrize("name", ["spread", "tag_flee"])
def test_each_agent_is_observed_once_per_world_state(name, monkeypatch):
    env = ENVS[name]()
    env.reset(seed=0)
    calls = []
    for e in env.envs:
        scenario = e.unwrapped.scenario
        observation = scenario.observation
        monkeypatch.setattr(scenario, "observation",
                            lambda agent, world, f=observation: calls.append(agent) or f(agent, world))
    env.step(np.zeros((2, env.n_agents), dtype=np.int64))
    # Once per agent and env, though PettingZoo's parallel step asks twice (last(), then the dict).
    assert len(calls) == len(env.envs) * len(env.envs[0].possible_agents)
