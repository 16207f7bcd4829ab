"""Every case of the JaxMARL 0.2.0 test vectors (data/smax_testvectors.json, from the spec) on 3m."""
from __future__ import annotations

import numpy as np
import pytest

from envs.smax import SMAXWorld
from envs.smax.heuristic_enemy import HeuristicPolicy

TOL = dict(rtol=1e-5, atol=1e-5)
AGENTS = ["ally_0", "ally_1", "ally_2", "enemy_0", "enemy_1", "enemy_2"]


def case(vectors: dict, name: str) -> dict:
    return next(c for c in vectors["cases"] if c["name"] == name)


@pytest.fixture(scope="module")
def world() -> SMAXWorld:
    return SMAXWorld("3m")


def static_state(world, vectors, make_state):
    s = case(vectors, "static_obs")["state"]
    return make_state(world, s["unit_positions"], s["unit_health"], s["unit_alive"], s["unit_types"],
                      s["unit_weapon_cooldowns"], s["prev_movement_actions"], s["prev_attack_actions"])


def test_static_obs(world, vectors, make_state):
    expected = case(vectors, "static_obs")["obs"]
    obs = world.get_obs(static_state(world, vectors, make_state))[0]
    for i, agent in enumerate(AGENTS):
        np.testing.assert_allclose(obs[i], expected[agent], err_msg=agent, **TOL)


def test_static_obs_per_team_equals_all(world, vectors, make_state):
    state = static_state(world, vectors, make_state)
    full = world.get_obs(state)
    np.testing.assert_array_equal(world.get_obs(state, team=0), full[:, :3])
    np.testing.assert_array_equal(world.get_obs(state, team=1), full[:, 3:])


def test_static_world_state(world, vectors, make_state):
    expected = case(vectors, "static_obs")["world_state"]
    np.testing.assert_allclose(world.get_world_state(static_state(world, vectors, make_state))[0], expected, **TOL)


def test_static_avail_actions(world, vectors, make_state):
    expected = case(vectors, "static_obs")["avail_actions"]
    allies, enemies = world.get_avail_actions(static_state(world, vectors, make_state))
    for i in range(3):
        np.testing.assert_array_equal(allies[0, i], expected[AGENTS[i]])
        np.testing.assert_array_equal(enemies[0, i], expected[AGENTS[3 + i]])


def test_move_step(world, vectors, make_state):
    c = case(vectors, "move_step")
    state = make_state(world, c["state_in_positions"], c["state_in_health"])
    actions = np.asarray([[c["actions"][a] for a in AGENTS]])
    nxt, rewards, done = world.step(state, actions, np.random.default_rng(0))
    np.testing.assert_allclose(nxt.unit_positions[0], c["positions_out"], **TOL)
    np.testing.assert_allclose(nxt.unit_health[0], c["health_out"], **TOL)
    np.testing.assert_array_equal(nxt.unit_alive[0], c["alive_out"])
    np.testing.assert_allclose(rewards[0], [c["rewards"]["ally_0"], c["rewards"]["enemy_0"]], **TOL)
    assert done[0] == c["dones"]["__all__"]
    np.testing.assert_array_equal(~nxt.unit_alive[0], [c["dones"][a] for a in AGENTS])
    assert nxt.step[0] == c["step_out"]
    np.testing.assert_allclose(nxt.unit_weapon_cooldowns[0], c["cooldowns_out"], **TOL)


def test_attack_step(world, vectors, make_state):
    c = case(vectors, "attack_step")
    state = make_state(world, c["state_in_positions"])
    actions = np.asarray([[c["actions"][a] for a in AGENTS]])
    nxt, rewards, _ = world.step(state, actions, np.random.default_rng(0))
    np.testing.assert_allclose(nxt.unit_health[0], c["health_out"], **TOL)
    np.testing.assert_allclose(rewards[0], [c["rewards"]["ally_0"], c["rewards"]["enemy_0"]], **TOL)
    # the jitter is random: compare the idle unit exactly and the shooters' range
    key = next(k for k in c if k.startswith("cooldowns_out"))
    jax_cd = np.asarray(c[key])
    fired = np.asarray([a >= 5 for a in [c["actions"][a] for a in AGENTS]])
    fired[4] = False
    low, high = 0.61 - 1 / 16 - 7 / 16, 0.61 + 2 / 16 - 7 / 16
    assert np.all((jax_cd[fired] >= low) & (jax_cd[fired] <= high))
    ours = nxt.unit_weapon_cooldowns[0]
    assert np.all((ours[fired] >= low - 1e-6) & (ours[fired] <= high + 1e-6))
    np.testing.assert_allclose(ours[~fired], jax_cd[~fired], **TOL)


@pytest.mark.parametrize("config", ["A", "B"])
def test_heuristic_enemy_0(world, vectors, make_state, config):
    c = case(vectors, "heuristic_enemy_0")
    state = make_state(world, c[f"{config}_positions"])
    policy = HeuristicPolicy(world, team=1, shoot=True, attack_mode="closest")
    obs = world.get_obs(state, team=1)
    actions, policy_state = policy(obs, policy.initial_state(1), np.random.default_rng(0))
    assert actions[0, 0] == c[f"{config}_action"]
    expected = c[f"{config}_policy_state"]
    np.testing.assert_allclose(policy_state.default_target[0, 0], expected["default_target"], **TOL)
    assert policy_state.last_attacked_enemy[0, 0] == expected["last_attacked_enemy"]
