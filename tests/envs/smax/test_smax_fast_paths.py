"""The speed paths of the SMAX port give bit-identical results to the literal rules."""
import numpy as np
import pytest

from envs.smax.streams import EnvStreams
from envs.smax.world import SMAXWorld

STATE_FIELDS = ("unit_positions", "unit_alive", "unit_health", "unit_weapon_cooldowns",
                "prev_movement_actions", "prev_attack_actions", "step", "done")


def _rollout(world: SMAXWorld, batch: int, seed: int, steps: int):
    """Random in-range actions for both teams; every state, reward and done of the rollout."""
    rng = np.random.default_rng(seed)
    state = world.reset(np.random.default_rng(seed + 1), batch)
    out = []
    for _ in range(steps):
        actions = (rng.random((batch, world.num_units)) * world.num_actions_per_unit).astype(np.int64)
        state, rewards, done = world.step(state, actions, rng)
        out.append(([getattr(state, f).copy() for f in STATE_FIELDS], rewards, done))
    return out


@pytest.mark.parametrize("map_name, batch, kwargs", [
    ("3m", 1, {}),
    ("3m", 8, {}),
    ("2s3z", 8, {}),
    ("3m", 8, {"walls_cause_death": False}),
    ("5m_vs_6m", 4, {"map_width": 20.0, "map_height": 24.0}),
    ("smacv2_10_units", 8, {}),
    ("27m_vs_30m", 2, {}),
])
def test_fast_step_equals_the_literal_step_bitwise(map_name, batch, kwargs):
    fast = SMAXWorld(map_name, **kwargs)
    literal = SMAXWorld(map_name, **kwargs)
    literal._literal = True
    for (f_state, f_rewards, f_done), (l_state, l_rewards, l_done) in zip(
        _rollout(fast, batch, 3, 40), _rollout(literal, batch, 3, 40)
    ):
        for name, a, b in zip(STATE_FIELDS, f_state, l_state):
            np.testing.assert_array_equal(a, b, err_msg=name)
        np.testing.assert_array_equal(f_rewards, l_rewards)
        np.testing.assert_array_equal(f_done, l_done)


def test_hand_made_odd_states_take_the_literal_path():
    # a dead unit with health left and one outside the map: the fast-path invariants fail
    world = SMAXWorld("3m")
    state = world.reset(np.random.default_rng(0), 2)
    state.unit_alive[0, 1] = False
    state.unit_alive[1, 4] = False
    state.unit_positions[1, 4] = (-1.0, 5.0)
    actions = np.full((2, 6), 4)
    actions[:, 3:] = 5
    literal = SMAXWorld("3m")
    literal._literal = True
    a, ra, _ = world.step(state, actions, np.random.default_rng(1))
    b, rb, _ = literal.step(state, actions, np.random.default_rng(1))
    for name in STATE_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(ra, rb)


def test_changed_unit_types_are_not_served_from_the_cache():
    world = SMAXWorld("smacv2_10_units")
    first = world.reset(np.random.default_rng(0), 4)
    second = world.reset(np.random.default_rng(5), 4)
    assert not np.array_equal(first.unit_types, second.unit_types)
    actions = np.full((4, world.num_units), 1)
    world.step(first, actions, np.random.default_rng(2))
    cached, _, _ = world.step(second, actions, np.random.default_rng(3))
    fresh, _, _ = SMAXWorld("smacv2_10_units").step(second, actions, np.random.default_rng(3))
    for name in STATE_FIELDS:
        np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name), err_msg=name)


def test_stream_values_do_not_depend_on_the_refill_size():
    small = EnvStreams.from_seed(7, 3, chunk=1)
    big = EnvStreams.from_seed(7, 3, chunk=4096)
    for shape in [(5,), (2000,), (3, 7), (1,), (9000,)]:
        np.testing.assert_array_equal(small.draw(shape), big.draw(shape))


def test_observations_equal_their_contiguous_copy():
    world = SMAXWorld("2s3z", see_enemy_actions=False)
    state = world.reset(np.random.default_rng(0), 3)
    state, _, _ = world.step(state, np.full((3, world.num_units), 5), np.random.default_rng(1))
    obs = world.get_obs(state)
    assert obs.shape == (3, world.num_units, world.obs_dim)
    np.testing.assert_array_equal(np.ascontiguousarray(obs).reshape(3, world.num_units, -1), obs)
    np.testing.assert_array_equal(world.get_obs(state, team=1), obs[:, world.num_allies:])


@pytest.mark.parametrize("map_name", ["3m", "5m_vs_6m", "3s_vs_5z", "smacv2_10_units"])
def test_avail_from_the_observation_pass_equals_avail_actions(map_name):
    world = SMAXWorld(map_name)
    rng = np.random.default_rng(0)
    state = world.reset(rng, 8)
    for _ in range(20):
        actions = (rng.random((8, world.num_units)) * world.num_actions_per_unit).astype(np.int64)
        state, _, _ = world.step(state, actions, rng)
        obs, allies, enemies = world.observer.unit_list_and_avail(state)
        np.testing.assert_array_equal(obs, world.get_obs(state))
        expected = world.get_avail_actions(state)
        for got, want in zip((allies, enemies), expected):
            assert got.dtype == want.dtype and got.shape == want.shape
            np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("map_name", ["3m", "27m_vs_30m", "smacv2_10_units"])
def test_stepping_in_blocks_of_envs_equals_one_block(monkeypatch, map_name):
    import envs.smax.world as world_module

    world = SMAXWorld(map_name)
    monkeypatch.setattr(world_module, "_PAIRS_PER_BLOCK", 1 << 30)
    whole = _rollout(world, 7, 11, 12)
    monkeypatch.setattr(world_module, "_PAIRS_PER_BLOCK", 3 * world.num_units ** 2)  # blocks of 3, 3, 1 envs
    blocks = _rollout(world, 7, 11, 12)
    for (w_state, w_rewards, w_done), (b_state, b_rewards, b_done) in zip(whole, blocks):
        for name, a, b in zip(STATE_FIELDS, w_state, b_state):
            np.testing.assert_array_equal(a, b, err_msg=name)
        np.testing.assert_array_equal(w_rewards, b_rewards)
        np.testing.assert_array_equal(w_done, b_done)


def test_observing_in_blocks_of_envs_equals_one_block(monkeypatch):
    import envs.smax.observations as observations_module

    world = SMAXWorld("2s3z", see_enemy_actions=False)
    rng = np.random.default_rng(4)
    state = world.reset(rng, 7)
    state, _, _ = world.step(state, (rng.random((7, 10)) * world.num_actions_per_unit).astype(np.int64), rng)
    whole = world.observer.unit_list_and_avail(state)
    whole_team = world.get_obs(state, team=1)
    monkeypatch.setattr(observations_module, "_PAIRS_PER_BLOCK", 3 * 10 ** 2)  # blocks of 3, 3, 1 envs
    for a, b in zip(whole, world.observer.unit_list_and_avail(state)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(whole_team, world.get_obs(state, team=1))


def test_env_observations_survive_the_reused_buffer():
    from envs.smax.smax_env import SMAXEnv

    env = SMAXEnv(batch_size=3, map_name="3m")
    env.reset(0)
    first = env.get_obs()
    kept = first.copy()
    avail = env.get_avail_actions()
    env.step(np.full((3, 3), 4))
    second = env.get_obs()
    np.testing.assert_array_equal(first, kept)
    assert not np.shares_memory(first, second)
    world = env.world
    np.testing.assert_array_equal(second, world.get_obs(env.get_state_snapshot(), team=0))
    np.testing.assert_array_equal(env.get_avail_actions(), world.get_avail_actions(env.get_state_snapshot())[0])
    assert avail.shape == env.get_avail_actions().shape
