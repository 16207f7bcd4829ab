"""The compiled SMAX kernels against the literal numpy statement of the rules (reference.py), bit for bit."""
import numpy as np
import pytest

from envs.smax import SMAXState, SMAXWorld
from envs.smax.streams import EnvStreams
from envs.smax.world_kernels import push_batch
from smax_reference import reference_avail, reference_obs, reference_push, reference_step

STATE_FIELDS = ("unit_positions", "unit_alive", "unit_health", "unit_weapon_cooldowns",
                "prev_movement_actions", "prev_attack_actions", "prev_actions", "step", "done")
V002 = {"jaxmarl_version": "0.0.2"}


def assert_states_equal(a: SMAXState, b: SMAXState) -> None:
    for name in STATE_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def random_actions(world: SMAXWorld, rng: np.random.Generator, batch: int) -> np.ndarray:
    return (rng.random((batch, world.num_units)) * world.num_actions_per_unit).astype(np.int64)


def jitter_of(world: SMAXWorld, seed: int, batch: int) -> np.ndarray:
    """The cooldown draws ``world.step`` makes from ``default_rng(seed)``."""
    return np.random.default_rng(seed).random((batch, world.world_steps_per_env_step, world.num_units), dtype=np.float32)


@pytest.mark.parametrize("map_name, batch, kwargs", [
    ("3m", 1, {}),
    ("3m", 8, {}),
    ("2s3z", 8, {}),
    ("3m", 8, {"walls_cause_death": False}),
    ("3m", 8, {"use_self_play_reward": True}),
    ("5m_vs_6m", 4, {"map_width": 20.0, "map_height": 24.0}),
    ("3s_vs_5z", 4, {"see_enemy_actions": False}),
    ("smacv2_10_units", 8, {}),
    ("27m_vs_30m", 2, {"map_width": 20.0, "map_height": 20.0}),
    ("3m", 8, V002),
    ("2s3z", 8, V002),
    ("3s_vs_5z", 4, {**V002, "see_enemy_actions": False}),
    ("5m_vs_6m", 4, {**V002, "map_width": 20.0, "map_height": 24.0}),
    ("smacv2_10_units", 8, V002),
])
def test_compiled_core_equals_the_reference_bitwise(map_name, batch, kwargs):
    """Along a random rollout: each step, observation and avail mask equals the reference's."""
    world = SMAXWorld(map_name, **kwargs)
    rng = np.random.default_rng(3)
    state = world.reset(rng, batch)
    damaged = False
    for t in range(40):
        actions = random_actions(world, rng, batch)
        nxt, rewards, done = world.step(state, actions, np.random.default_rng(t))
        expected, expected_rewards = reference_step(world, state, actions, jitter_of(world, t, batch))
        assert_states_equal(nxt, expected)
        np.testing.assert_array_equal(rewards, expected_rewards)
        np.testing.assert_array_equal(done, expected.done)
        np.testing.assert_array_equal(world.get_obs(nxt), reference_obs(world, nxt))
        for got, want in zip(world.get_avail_actions(nxt), reference_avail(world, nxt)):
            assert got.dtype == want.dtype
            np.testing.assert_array_equal(got, want)
        damaged |= bool((nxt.unit_health != state.unit_health).any())
        state = nxt
    assert damaged  # the rollout reached fights or walls


def test_hand_made_odd_states_follow_the_rules():
    # a dead unit with health left, one outside the map, one alive at 0 health; int64 types
    world = SMAXWorld("3m")
    state = world.reset(np.random.default_rng(0), 2)
    state.unit_alive[0, 1] = False
    state.unit_alive[1, 4] = False
    state.unit_positions[1, 4] = (-1.0, 5.0)
    state.unit_health[1, 2] = 0.0
    state.unit_types = state.unit_types.astype(np.int64)
    actions = np.full((2, 6), 4)
    actions[:, 3:] = 5
    nxt, rewards, _ = world.step(state, actions, np.random.default_rng(1))
    expected, expected_rewards = reference_step(world, state.canonical(), actions, jitter_of(world, 1, 2))
    assert_states_equal(nxt, expected)
    np.testing.assert_array_equal(rewards, expected_rewards)
    assert nxt.unit_alive[0, 1] and not nxt.unit_alive[1, 2]  # alive := health > 0 in every substep


def test_jaxmarl_002_dead_units_move_push_and_attackers_stay_unclipped():
    # 0.0.2: a dead unit that moves walks and pushes a living one; an attacker pushed outside the
    # map keeps its position (and dies on the wall); every unit that moves or stops is clipped
    world = SMAXWorld("3m", jaxmarl_version="0.0.2")
    state = world.reset(np.random.default_rng(0), 1)
    state.unit_positions[0] = [(10.0, 10.0), (10.3, 10.0), (-0.2, 20.0), (20.0, 20.0), (25.0, 5.0), (30.0, 30.0)]
    state.unit_health[0, 0] = 0.0
    state.unit_alive[0, 0] = False
    actions = np.asarray([[1, 4, 5, 4, 3, 4]])  # dead ally 0 walks east into ally 1; ally 2 attacks
    nxt, rewards, _ = world.step(state, actions, np.random.default_rng(1))
    expected, expected_rewards = reference_step(world, state, actions, jitter_of(world, 1, 1))
    assert_states_equal(nxt, expected)
    np.testing.assert_array_equal(rewards, expected_rewards)
    pos = nxt.unit_positions[0]
    assert pos[0, 0] > 10.0 and pos[1, 0] > 10.3  # the dead unit moved and pushed
    assert pos[2, 0] == np.float32(-0.2) and not nxt.unit_alive[0, 2]  # an attacker is not clipped
    # the 0.2.0 rules on the same state: the dead unit stays and nobody is pushed by it
    old = SMAXWorld("3m")
    frozen, _, _ = old.step(state, actions, np.random.default_rng(1))
    assert frozen.unit_positions[0, 0, 0] == 10.0 and frozen.unit_positions[0, 2, 0] == 0.0


def test_jaxmarl_002_starts_at_the_32_by_32_centres():
    # 0.0.2 hard-codes (8, 16) and (24, 16); 0.2.0 uses (W/4, H/2) and (3W/4, H/2)
    for version, centres in (("0.0.2", [(8, 16), (24, 16)]), ("0.2.0", [(5, 12), (15, 12)])):
        world = SMAXWorld("3m", map_width=20.0, map_height=24.0, jaxmarl_version=version)
        pos = world.reset(np.random.default_rng(0), 64).unit_positions
        np.testing.assert_allclose(pos[:, :3].mean(axis=(0, 1)), centres[0], atol=0.4)
        np.testing.assert_allclose(pos[:, 3:].mean(axis=(0, 1)), centres[1], atol=0.4)


def test_the_push_skips_no_overlapping_pair():
    # 30 units in a 4 x 4 box: many overlaps, and pairs at every distance around r_i + r_j
    world = SMAXWorld("27m_vs_30m")
    rng = np.random.default_rng(0)
    for spread in (4.0, 9.0):
        positions = (16.0 + (rng.random((6, 57, 2)) - 0.5) * spread).astype(np.float32)
        alive = rng.random((6, 57)) < 0.9
        types = np.zeros((6, 57), dtype=np.uint8)
        before = positions.copy()
        expected = reference_push(positions, alive, world.unit_type_radiuses[types])
        push_batch(positions, alive, types, world._type_table)
        assert np.abs(positions - before).max() > 0.1
        np.testing.assert_array_equal(positions[~alive], before[~alive])
        np.testing.assert_array_equal(positions, expected)


def test_done_envs_are_returned_unchanged():
    world = SMAXWorld("3m")
    state = world.reset(np.random.default_rng(0), 3)
    state.done[1] = True
    state.prev_attack_actions[1] = 7
    nxt, rewards, done = world.step(state, np.full((3, 6), 1), np.random.default_rng(1))
    for name in STATE_FIELDS:
        np.testing.assert_array_equal(getattr(nxt, name)[1], getattr(state, name)[1], err_msg=name)
    assert not rewards[1].any() and done[1]
    assert not np.array_equal(nxt.unit_positions[0], state.unit_positions[0])


def test_stream_values_do_not_depend_on_the_refill_size():
    small = EnvStreams.from_seed(7, 3, chunk=1)
    big = EnvStreams.from_seed(7, 3, chunk=4096)
    for shape in [(5,), (2000,), (3, 7), (1,), (9000,)]:
        np.testing.assert_array_equal(small.draw(shape), big.draw(shape))


def test_team_observations_are_the_rows_of_all_observations():
    world = SMAXWorld("2s3z", see_enemy_actions=False)
    state = world.reset(np.random.default_rng(0), 3)
    state, _, _ = world.step(state, np.full((3, world.num_units), 5), np.random.default_rng(1))
    obs = world.get_obs(state)
    assert obs.shape == (3, world.num_units, world.obs_dim) and obs.flags.c_contiguous
    np.testing.assert_array_equal(world.get_obs(state, team=0), obs[:, : world.num_allies])
    np.testing.assert_array_equal(world.get_obs(state, team=1), obs[:, world.num_allies:])


def test_env_getters_return_independent_copies():
    from envs.smax.smax_env import SMAXEnv

    env = SMAXEnv(batch_size=3, map_name="3m")
    env.reset(0)
    first = env.get_obs()
    kept = first.copy()
    first_avail = env.get_avail_actions()
    first_avail[:] = 0
    env.step(np.full((3, 3), 4))
    second = env.get_obs()
    np.testing.assert_array_equal(first, kept)
    assert not np.shares_memory(first, second)
    world = env.world
    np.testing.assert_array_equal(second, world.get_obs(env.get_state_snapshot(), team=0))
    np.testing.assert_array_equal(env.get_avail_actions(), world.get_avail_actions(env.get_state_snapshot())[0])
    np.testing.assert_array_equal(env.get_state(), world.get_world_state(env.get_state_snapshot()))
