"""Per-rule tests of SMAXWorld, written from the spec (shared/specs/smax.md, jaxmarl 0.2.0)."""
from __future__ import annotations

import numpy as np
import pytest

from envs.smax import SCENARIOS, Scenario, SMAXWorld, UNIT_TYPE_STATS
from envs.smax.streams import EnvStreams

RNG = np.random.default_rng
STOP = 4


def one_v_one(**kwargs) -> SMAXWorld:
    return SMAXWorld("1v1", scenario=Scenario((0, 0), 1, 1), **kwargs)


def step(world, state, actions, seed=0):
    return world.step(state, np.asarray([actions]), RNG(seed))


# ------------------------------------------------------------------------ movement
@pytest.mark.parametrize("unit_type", range(6))
@pytest.mark.parametrize("action,direction", [(0, (0, 1)), (1, (1, 0)), (2, (0, -1)), (3, (-1, 0)), (4, (0, 0))])
def test_movement_per_action_and_type(make_state, unit_type, action, direction):
    world = one_v_one()
    state = make_state(world, [[10.0, 10.0], [25.0, 25.0]], types=[unit_type, 0])
    nxt, _, _ = step(world, state, [action, STOP])
    speed = UNIT_TYPE_STATS["unit_type_velocities"][unit_type]
    expected = np.asarray([10.0, 10.0]) + np.asarray(direction) * speed * 0.5  # 8 substeps of 1/16 s
    np.testing.assert_allclose(nxt.unit_positions[0, 0], expected, atol=1e-5)
    np.testing.assert_array_equal(nxt.prev_movement_actions[0, 0], direction)
    assert nxt.prev_attack_actions[0, 0] == 0


def test_attack_action_stands_still_and_is_recorded(make_state):
    world = one_v_one()
    state = make_state(world, [[10.0, 10.0], [20.0, 10.0]])  # out of range
    nxt, rewards, _ = step(world, state, [5, 5])
    np.testing.assert_array_equal(nxt.unit_positions, state.unit_positions)
    np.testing.assert_array_equal(nxt.prev_attack_actions[0], [5, 5])
    np.testing.assert_array_equal(nxt.prev_movement_actions[0], [[0, 0], [0, 0]])
    np.testing.assert_array_equal(rewards[0], [0, 0])


def test_dead_units_do_not_move(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [12, 10], [14, 10], [25, 10], [25, 14], [25, 18]],
                       health=[0, 45, 45, 45, 45, 45])
    nxt, _, _ = step(world, state, [1, 1, 1, STOP, STOP, STOP])
    np.testing.assert_array_equal(nxt.unit_positions[0, 0], [10, 10])
    assert nxt.unit_positions[0, 1, 0] > 12


# ---------------------------------------------------------------------------- walls
def test_walking_into_a_wall_kills_and_pays_the_other_team(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[0.1, 10], [8, 16], [8, 20], [24, 10], [24, 14], [24, 18]])
    nxt, rewards, done = step(world, state, [3, STOP, STOP, STOP, STOP, STOP])
    assert not nxt.unit_alive[0, 0] and nxt.unit_health[0, 0] == 0
    np.testing.assert_allclose(nxt.unit_positions[0, 0], [0.0, 10.0])
    np.testing.assert_allclose(rewards[0], [0.0, 1.0 / 3.0], rtol=1e-6)
    assert not done[0]


def test_walls_without_death_clip(make_state):
    world = SMAXWorld("3m", walls_cause_death=False)
    state = make_state(world, [[0.1, 10], [8, 16], [8, 20], [24, 10], [24, 14], [31.9, 18]])
    nxt, rewards, _ = step(world, state, [3, STOP, STOP, STOP, STOP, 1])
    assert nxt.unit_alive[0].all()
    np.testing.assert_allclose(nxt.unit_positions[0, 0], [0.0, 10.0])
    np.testing.assert_allclose(nxt.unit_positions[0, 5], [32.0, 18.0])
    np.testing.assert_array_equal(rewards[0], [0, 0])


# ----------------------------------------------------------------------------- push
def test_push_separates_an_overlapping_pair_exactly(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [10.2, 10], [8, 20], [24, 10], [24, 14], [24, 18]])
    nxt, _, _ = step(world, state, [STOP] * 6)
    # 0.2 apart with radii 0.375 + 0.375: each moves 0.275, ending 0.75 apart
    np.testing.assert_allclose(nxt.unit_positions[0, 0], [9.725, 10], atol=1e-5)
    np.testing.assert_allclose(nxt.unit_positions[0, 1], [10.475, 10], atol=1e-5)


def test_dead_units_neither_push_nor_are_pushed(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [10.2, 10], [8, 20], [24, 10], [24, 14], [24, 18]],
                       health=[45, 0, 45, 45, 45, 45])
    nxt, _, _ = step(world, state, [STOP] * 6)
    np.testing.assert_array_equal(nxt.unit_positions[0, :2], state.unit_positions[0, :2])


# --------------------------------------------------------------------------- attacks
def test_damage_of_two_attackers_adds_up(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [10, 12], [5, 25], [13, 11], [25, 25], [28, 28]])
    nxt, rewards, _ = step(world, state, [5, 5, STOP, STOP, STOP, STOP])
    assert nxt.unit_health[0, 3] == 45 - 2 * 9
    np.testing.assert_allclose(rewards[0, 0], 18 / 45 / 3, rtol=1e-6)


def test_health_is_clipped_at_zero(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [10, 12], [10, 14], [13, 11], [25, 25], [28, 28]],
                       health=[45, 45, 45, 10, 45, 45])
    nxt, rewards, _ = step(world, state, [5, 5, 5, STOP, STOP, STOP])
    assert nxt.unit_health[0, 3] == 0 and not nxt.unit_alive[0, 3]
    np.testing.assert_allclose(rewards[0, 0], 10 / 45 / 3, rtol=1e-6)  # no overkill reward


def test_cooldown_after_a_shot_and_unfloored_decrement(make_state):
    world = SMAXWorld("3m")
    shooters = []
    for seed in range(200):
        state = make_state(world, [[10, 10], [5, 25], [2, 30], [13, 10], [25, 25], [28, 28]])
        nxt, _, _ = step(world, state, [5, STOP, STOP, STOP, STOP, STOP], seed=seed)
        shooters.append(nxt.unit_weapon_cooldowns[0, 0])
        np.testing.assert_allclose(nxt.unit_weapon_cooldowns[0, 1:], -0.5)
    shooters = np.asarray(shooters)
    # fired in substep 0: base + U(-dt, 2 dt), then 7 decrements of dt
    low, high = 0.61 - 1 / 16 - 7 / 16, 0.61 + 2 / 16 - 7 / 16
    assert shooters.min() >= low - 1e-6 and shooters.max() <= high + 1e-6
    assert shooters.min() < low + 0.02 and shooters.max() > high - 0.02  # spans the whole range
    state = make_state(world, [[10, 10], [5, 25], [2, 30], [25, 10], [25, 25], [28, 28]])
    for _ in range(11):
        state, _, _ = world.step(state, np.full((1, 6), STOP), RNG(0))
    np.testing.assert_allclose(state.unit_weapon_cooldowns[0], -5.5, atol=1e-5)


def test_one_marine_shot_per_step_from_zero_cooldown(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [5, 25], [2, 30], [13, 10], [25, 25], [28, 28]])
    nxt, _, _ = step(world, state, [5, STOP, STOP, STOP, STOP, STOP])
    assert nxt.unit_health[0, 3] == 36


def test_attack_range_is_strict(make_state):
    world = SMAXWorld("3m")
    exact = make_state(world, [[10, 10], [5, 25], [2, 30], [13, 14], [25, 25], [28, 28]])  # distance 5.0
    nxt, _, _ = step(world, exact, [5, STOP, STOP, STOP, STOP, STOP])
    assert nxt.unit_health[0, 3] == 45
    assert world.get_avail_actions(exact)[0][0, 0, 5] == 0
    inside = make_state(world, [[10, 10], [5, 25], [2, 30], [13, 13.99], [25, 25], [28, 28]])
    nxt, _, _ = step(world, inside, [5, STOP, STOP, STOP, STOP, STOP])
    assert nxt.unit_health[0, 3] == 36
    assert world.get_avail_actions(inside)[0][0, 0, 5] == 1


def test_attacking_a_target_that_walks_into_range(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [5, 25], [2, 30], [15.2, 10], [25, 25], [28, 28]])
    nxt, _, _ = step(world, state, [5, STOP, STOP, 3, STOP, STOP])
    assert nxt.unit_health[0, 3] == 36
    # the hit came on the 3rd substep (distance < 5 from then on): base + eps - 5 dt
    assert 0.61 - 1 / 16 - 5 / 16 - 1e-6 <= nxt.unit_weapon_cooldowns[0, 0] <= 0.61 + 2 / 16 - 5 / 16 + 1e-6


def test_enemy_attack_slots_are_reversed(make_state):
    world = SMAXWorld("3m")
    positions = [[10, 10], [10, 12], [10, 14], [13, 12], [25, 25], [28, 28]]
    for action, target in [(5, 2), (6, 1), (7, 0)]:
        nxt, _, _ = step(world, make_state(world, positions), [STOP, STOP, STOP, action, STOP, STOP])
        damaged = np.flatnonzero(nxt.unit_health[0] < 45)
        np.testing.assert_array_equal(damaged, [target])
    avail_allies, avail_enemies = world.get_avail_actions(make_state(world, [[10, 10], [19, 12], [20, 14], [13, 12], [25, 25], [28, 28]]))
    np.testing.assert_array_equal(avail_enemies[0, 0], [1, 1, 1, 1, 1, 0, 0, 1])  # only ally 0 in range = slot 2


def test_ally_attack_slot_k_is_enemy_k(make_state):
    world = SMAXWorld("3m")
    positions = [[10, 10], [5, 25], [2, 30], [13, 10], [13, 12], [13, 8]]
    for action, target in [(5, 3), (6, 4), (7, 5)]:
        nxt, _, _ = step(world, make_state(world, positions), [action, STOP, STOP, STOP, STOP, STOP])
        np.testing.assert_array_equal(np.flatnonzero(nxt.unit_health[0] < 45), [target])


# ------------------------------------------------------------------- observations
def test_sight_range_is_strict(make_state):
    world = SMAXWorld("3m")
    at_range = make_state(world, [[10, 10], [5, 25], [2, 30], [19, 10], [25, 25], [28, 28]])  # 9.0 away
    assert np.all(world.get_obs(at_range)[0, 0, 26:39] == 0)
    inside = make_state(world, [[10, 10], [5, 25], [2, 30], [18.99, 10], [25, 25], [28, 28]])
    slot = world.get_obs(inside)[0, 0, 26:39]
    np.testing.assert_allclose(slot[:3], [1.0, 8.99 / 9, 0.0], rtol=1e-5)


def test_enemy_observation_order_is_reversed(make_state):
    world = SMAXWorld("3m")
    health = [40, 35, 30, 25, 20, 15]
    state = make_state(world, [[10, 10], [11, 10], [12, 10], [13, 10], [14, 10], [15, 10]], health=health)
    obs = world.get_obs(state)
    first_features = obs[0, :, 0:65:13] * 45
    np.testing.assert_allclose(first_features[0], [35, 30, 25, 20, 15], rtol=1e-5)  # ally 0: a1 a2 e0 e1 e2
    np.testing.assert_allclose(first_features[3], [15, 20, 30, 35, 40], rtol=1e-5)  # enemy 0: e2 e1 a2 a1 a0
    np.testing.assert_allclose(first_features[5], [20, 25, 30, 35, 40], rtol=1e-5)  # enemy 2: e1 e0 a2 a1 a0


def test_dead_observer_sees_nothing_and_may_only_stop(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [11, 10], [12, 10], [13, 10], [14, 10], [15, 10]],
                       health=[0, 45, 45, 45, 45, 45])
    assert np.all(world.get_obs(state)[0, 0] == 0)
    assert np.all(world.get_obs(state)[0, 1, 0:13] == 0)  # the dead ally's slot
    np.testing.assert_array_equal(world.get_avail_actions(state)[0][0, 0], [0, 0, 0, 0, 1, 0, 0, 0])


def test_hidden_enemy_actions(make_state):
    world = SMAXWorld("3m", see_enemy_actions=False)
    moves = [[0, 1]] * 6
    state = make_state(world, [[10, 10], [11, 10], [12, 10], [13, 10], [14, 10], [15, 10]],
                       prev_moves=moves, prev_attacks=[5, 6, 7, 5, 6, 7])
    obs = world.get_obs(state)[0, 0]
    np.testing.assert_allclose(obs[3:6], [0, 1, 6 / 7], rtol=1e-6)  # teammate ally 1
    np.testing.assert_array_equal(obs[26 + 3 : 26 + 6], [0, 0, 0])  # enemy 0


def test_world_state_raw_values(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [11, 10], [12, 10], [13, 10], [14, 10], [15, 10]],
                       health=[45, 0, 45, 45, 45, 9], cooldowns=[-7.5, 0, 0, 0, 0, 0.3])
    ws = world.get_world_state(state)[0]
    np.testing.assert_allclose(ws[:10], [1, 10, 10, -7.5, 1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(ws[10:20], 0)  # dead unit
    np.testing.assert_allclose(ws[50:54], [0.2, 15, 10, 0.3], rtol=1e-6)
    np.testing.assert_array_equal(ws[60:66], [0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(ws[66:72], 0)


# ------------------------------------------------------------------- reward, done
def test_draw_gives_no_bonus_and_last_kill_does(make_state):
    world = one_v_one()
    both = make_state(world, [[10, 10], [13, 10]], health=[9, 9])
    nxt, rewards, done = step(world, both, [5, 5])
    np.testing.assert_allclose(rewards[0], [0.2, 0.2], rtol=1e-6)
    assert done[0] and not nxt.unit_alive[0].any()
    one = make_state(world, [[10, 10], [13, 10]], health=[45, 9])
    _, rewards, done = step(world, one, [5, STOP])
    np.testing.assert_allclose(rewards[0], [1.2, 0.0], rtol=1e-6)
    assert done[0]


def test_self_play_reward(make_state):
    world = one_v_one(use_self_play_reward=True)
    _, rewards, _ = step(world, make_state(world, [[10, 10], [13, 10]], health=[45, 9]), [5, STOP])
    np.testing.assert_array_equal(rewards[0], [1.0, -1.0])
    _, rewards, _ = step(world, make_state(world, [[10, 10], [13, 10]], health=[45, 9]), [STOP, 5])
    np.testing.assert_array_equal(rewards[0], [0.0, 0.0])  # damage is not rewarded
    _, rewards, _ = step(world, make_state(world, [[10, 10], [13, 10]], health=[9, 45]), [STOP, 5])
    np.testing.assert_array_equal(rewards[0], [-1.0, 1.0])
    _, rewards, _ = step(world, make_state(world, [[10, 10], [13, 10]], health=[9, 9]), [5, 5])
    np.testing.assert_array_equal(rewards[0], [0.0, 0.0])  # a draw: all enemies dead is not a loss
    _, rewards, _ = step(world, make_state(world, [[10, 10], [13, 10]]), [5, 5])
    np.testing.assert_array_equal(rewards[0], [0.0, 0.0])


def test_max_episode_length_is_max_steps_plus_one():
    world = SMAXWorld("3m")
    state = world.reset(RNG(0), 2)
    for t in range(1, 102):
        state, rewards, done = world.step(state, np.full((2, 6), STOP), RNG(t))
        assert done.all() == (t == 101), t
    assert state.step.tolist() == [101, 101]
    frozen, rewards, done = world.step(state, np.full((2, 6), STOP), RNG(0))
    assert done.all() and frozen.step.tolist() == [101, 101] and not rewards.any()


def test_reward_sums_over_the_whole_env_step(make_state):
    world = SMAXWorld("3m")
    # allies 0 and 1 fire at enemy 0 (18), enemy 2 fires at ally 1 (its slot 1)
    state = make_state(world, [[10, 10], [10, 12], [2, 30], [13, 11], [25, 25], [12, 14]])
    _, rewards, _ = step(world, state, [5, 5, STOP, STOP, STOP, 6])
    np.testing.assert_allclose(rewards[0], [18 / 45 / 3, 9 / 45 / 3], rtol=1e-6)


# -------------------------------------------------------------------- reset, maps
SPEC_DIMS = {  # map: (obs dim, ally actions, world state dim)
    "3m": (75, 8, 72), "8m": (205, 13, 192), "25m": (647, 30, 600), "5m_vs_6m": (140, 11, 132),
    "10m_vs_11m": (270, 16, 252), "27m_vs_30m": (738, 35, 684), "2s3z": (127, 10, 120),
    "3s5z": (205, 13, 192), "3s5z_vs_3s6z": (218, 14, 204), "3s_vs_5z": (101, 10, 96),
    "6h_vs_8z": (179, 13, 168), "smacv2_5_units": (127, 10, 120), "smacv2_10_units": (257, 15, 240),
    "smacv2_20_units": (517, 25, 480),
}


def test_fourteen_maps_registered():
    assert set(SCENARIOS) == set(SPEC_DIMS)


@pytest.mark.parametrize("map_name", sorted(SPEC_DIMS))
def test_dimensions_of_every_map(map_name):
    world = SMAXWorld(map_name)
    state = world.reset(RNG(0), 3)
    obs_dim, n_actions, state_dim = SPEC_DIMS[map_name]
    assert world.get_obs(state).shape == (3, world.num_units, obs_dim)
    assert world.get_world_state(state).shape == (3, state_dim)
    allies, enemies = world.get_avail_actions(state)
    assert allies.shape == (3, world.num_allies, n_actions)
    assert enemies.shape == (3, world.num_enemies, 5 + world.num_allies)
    actions = np.concatenate([np.full((3, world.num_allies), n_actions - 1), np.full((3, world.num_enemies), 5)], 1)
    nxt, rewards, done = world.step(state, actions, RNG(1))
    assert rewards.shape == (3, 2) and done.shape == (3,)


def test_unit_types_of_fixed_maps():
    world = SMAXWorld("3s5z_vs_3s6z")
    state = world.reset(RNG(0), 1)
    np.testing.assert_array_equal(state.unit_types[0], [2, 2, 2, 3, 3, 3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 3, 3])
    np.testing.assert_array_equal(state.unit_health[0], [160] * 3 + [150] * 5 + [160] * 3 + [150] * 6)
    np.testing.assert_array_equal(SMAXWorld("6h_vs_8z").reset(RNG(0), 1).unit_types[0], [5] * 6 + [3] * 8)


def test_standard_reset_layout():
    world = SMAXWorld("3m")
    state = world.reset(RNG(0), 4000)
    pos = state.unit_positions
    # one push pass may move units slightly beyond the U(-2, 2) box
    assert np.abs(pos[:, :3] - [8, 16]).max() < 2.5 and np.abs(pos[:, 3:] - [24, 16]).max() < 2.5
    np.testing.assert_allclose(pos[:, :3].mean(axis=(0, 1)), [8, 16], atol=0.05)
    assert state.unit_alive.all() and (state.unit_health == 45).all() and (state.step == 0).all()
    np.testing.assert_array_equal(state.unit_teams[0], [0, 0, 0, 1, 1, 1])


def test_smacv2_types_mirror_and_positions():
    world = SMAXWorld("smacv2_5_units")
    state = world.reset(RNG(0), 4000)
    types = state.unit_types
    np.testing.assert_array_equal(types[:, :5], types[:, 5:])
    np.testing.assert_allclose(np.bincount(types[:, :5].ravel(), minlength=6) / types[:, :5].size, 1 / 6, atol=0.02)
    np.testing.assert_array_equal(state.unit_health, world.unit_type_health[types])
    # reflect layout: enemy k mirrors ally k (up to the reset's push); surround: around the centre
    pos = state.unit_positions
    mirrored = np.abs(pos[:, 5:, 0] - (32 - pos[:, :5, 0])).max(axis=1) < 1.5
    assert 0.4 < mirrored.mean() < 0.6
    surround = ~mirrored
    inside = np.abs(pos[surround] - 16).max(axis=-1) < 3
    assert np.all(inside[:, :5].all(axis=1) | inside[:, 5:].all(axis=1))


def test_smacv2_units_spawned_on_walls_die_in_the_first_substep():
    world = SMAXWorld("smacv2_20_units")
    state = world.reset(RNG(3), 500)
    outside = ((state.unit_positions <= 0) | (state.unit_positions >= 32)).any(axis=-1)
    assert outside.any()
    nxt, _, _ = world.step(state, np.full((500, 40), STOP), RNG(1))
    assert not nxt.unit_alive[outside].any()


# ------------------------------------------------------------------- RNG, batching
def heuristic_rollout(world, streams, batch, steps):
    from envs.smax.heuristic_enemy import HeuristicPolicy

    allies, enemies = HeuristicPolicy(world, 0), HeuristicPolicy(world, 1)
    ps_a, ps_e = allies.initial_state(batch), enemies.initial_state(batch)
    state = world.reset(streams, batch)
    history = []
    for _ in range(steps):
        a, ps_a = allies(world.get_obs(state, 0), ps_a, streams)
        e, ps_e = enemies(world.get_obs(state, 1), ps_e, streams)
        state, rewards, done = world.step(state, np.concatenate([a, e], 1), streams)
        history.append((state, rewards))
    return history


@pytest.mark.parametrize("map_name", ["3m", "smacv2_5_units"])
def test_batch_equals_each_env_alone(map_name):
    world = SMAXWorld(map_name)
    batch = heuristic_rollout(world, EnvStreams.from_seed(7, 5), 5, 20)
    for b in range(5):
        alone = heuristic_rollout(world, EnvStreams([np.random.default_rng(7).spawn(5)[b]]), 1, 20)
        for (sb, rb), (sa, ra) in zip(batch, alone):
            mine = sb.index(b)
            np.testing.assert_allclose(mine.unit_positions, sa.unit_positions, atol=1e-6)
            np.testing.assert_array_equal(mine.unit_health, sa.unit_health)
            np.testing.assert_array_equal(mine.unit_alive, sa.unit_alive)
            np.testing.assert_array_equal(mine.unit_types, sa.unit_types)
            np.testing.assert_allclose(mine.unit_weapon_cooldowns, sa.unit_weapon_cooldowns, atol=1e-6)
            np.testing.assert_array_equal(mine.done, sa.done)
            np.testing.assert_allclose(rb[b], ra[0], atol=1e-6)


def test_seed_reproduces_and_seeds_differ():
    world = SMAXWorld("2s3z")
    first = heuristic_rollout(world, RNG(3), 4, 15)
    again = heuristic_rollout(world, RNG(3), 4, 15)
    other = heuristic_rollout(world, RNG(4), 4, 15)
    for (a, _), (b, _) in zip(first, again):
        np.testing.assert_array_equal(a.unit_positions, b.unit_positions)
        np.testing.assert_array_equal(a.unit_weapon_cooldowns, b.unit_weapon_cooldowns)
    assert not np.array_equal(first[-1][0].unit_positions, other[-1][0].unit_positions)


# --------------------------------------------------------------------- bad input
def test_unknown_map_lists_valid_maps():
    with pytest.raises(ValueError, match="unknown SMAX map 'MMM'.*3m.*smacv2_20_units"):
        SMAXWorld("MMM")


def test_unported_options_are_rejected():
    with pytest.raises(ValueError, match="conic"):
        SMAXWorld("3m", observation_type="conic")
    with pytest.raises(ValueError, match="continuous"):
        SMAXWorld("3m", action_type="continuous")


def test_bad_actions_name_env_unit_and_value():
    world = SMAXWorld("3m")
    state = world.reset(RNG(0), 2)
    actions = np.full((2, 6), STOP)
    actions[1, 4] = 8
    with pytest.raises(ValueError, match=r"env 1, unit 4: action 8 is out of range \[0, 8\)"):
        world.step(state, actions, RNG(0))
    actions[1, 4] = -1
    with pytest.raises(ValueError, match="env 1, unit 4: action -1"):
        world.step(state, actions, RNG(0))
    with pytest.raises(ValueError, match=r"shape \(2, 6\)"):
        world.step(state, np.full((2, 5), STOP), RNG(0))
    with pytest.raises(ValueError, match="integers"):
        world.step(state, np.full((2, 6), 4.0), RNG(0))
    huge = np.full((2, 6), STOP, dtype=np.uint64)
    huge[0, 2] = 2**64 - 1  # reported as given, not as its int64 cast -1
    with pytest.raises(ValueError, match="env 0, unit 2: action 18446744073709551615 is out of range"):
        world.step(state, huge, RNG(0))


def test_asymmetric_action_ranges():
    world = SMAXWorld("5m_vs_6m")
    state = world.reset(RNG(0), 1)
    actions = np.full((1, 11), STOP)
    actions[0, 0] = 10  # ally: 5 + 6 enemies
    world.step(state, actions, RNG(0))
    actions[0, 0], actions[0, 5] = STOP, 10  # enemy: 5 + 5 allies
    with pytest.raises(ValueError, match="env 0, unit 5: action 10 is out of range"):
        world.step(state, actions, RNG(0))


def test_bad_team_is_rejected():
    world = SMAXWorld("3m")
    with pytest.raises(ValueError, match="team must be"):
        world.get_obs(world.reset(RNG(0), 1), team=2)


def test_inconsistent_state_is_rejected_at_the_call():
    world = SMAXWorld("3m")
    state = world.reset(RNG(0), 2)
    state.unit_health = state.unit_health[:, :5]
    with pytest.raises(ValueError, match="SMAXState.unit_health must have shape"):
        world.step(state, np.full((2, 6), STOP), RNG(0))
    with pytest.raises(ValueError, match="unit_health"):
        world.get_obs(state)
    state = world.reset(RNG(0), 2)
    state.unit_positions = state.unit_positions[:1]
    with pytest.raises(ValueError, match="unit_positions"):
        world.get_avail_actions(state)

