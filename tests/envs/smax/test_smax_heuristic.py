"""The scripted policy's decisions on hand-built 3m states (spec section 7.2)."""
from __future__ import annotations

import numpy as np
import pytest

from envs.smax import SMAXWorld
from envs.smax.heuristic_enemy import HeuristicPolicy, HeuristicPolicyState

RNG = np.random.default_rng
FAR = [[25, 25], [28, 28]]


@pytest.fixture(scope="module")
def world() -> SMAXWorld:
    return SMAXWorld("3m")


def decide(world, policy, state, policy_state=None, seed=0):
    obs = world.get_obs(state, team=policy.team)
    policy_state = policy.initial_state(1) if policy_state is None else policy_state
    return policy(obs, policy_state, RNG(seed))


def test_closest_shootable_then_sticky(world, make_state):
    enemy = HeuristicPolicy(world, team=1)
    # allies 0, 1 at distances 4 and 3 from enemy 0; ally 2 out of sight
    state = make_state(world, [[16, 16], [20, 13], [5, 5], [20, 16]] + FAR)
    actions, ps = decide(world, enemy, state)
    assert actions[0, 0] == 6  # slot 1 = ally 1 (reversed order)
    assert ps.last_attacked_enemy[0, 0] == 1
    closer = make_state(world, [[18, 16], [20, 13], [5, 5], [20, 16]] + FAR)  # ally 0 now at 2
    actions, ps = decide(world, enemy, closer, ps)
    assert actions[0, 0] == 6 and ps.last_attacked_enemy[0, 0] == 1
    # the sticky target walks out of range: switch to the closest shootable one
    gone = make_state(world, [[18, 16], [20, 8], [5, 5], [20, 16]] + FAR)
    actions, ps = decide(world, enemy, gone, ps)
    assert actions[0, 0] == 7 and ps.last_attacked_enemy[0, 0] == 2


def test_ally_team_attacks_enemy_slots(world, make_state):
    ally = HeuristicPolicy(world, team=0)
    state = make_state(world, [[10, 10], [2, 30], [4, 30], [14, 10], [13, 10], [25, 25]])
    actions, ps = decide(world, ally, state)
    assert actions[0, 0] == 6  # enemy 1 is closest (3 < 4)
    assert ps.last_attacked_enemy[0, 0] == 1


def test_default_target_is_set_once_and_kept(world, make_state):
    enemy = HeuristicPolicy(world, team=1)
    state = make_state(world, [[2, 2], [3, 2], [2, 3], [24, 20]] + FAR)
    actions, ps = decide(world, enemy, state)
    assert actions[0, 0] == 3
    np.testing.assert_allclose(ps.default_target[0, 0], [8, 12], atol=1e-5)
    assert ps.last_attacked_enemy[0, 0] == -1
    moved = make_state(world, [[2, 2], [3, 2], [2, 3], [10, 20]] + FAR)
    actions, ps = decide(world, enemy, moved, ps)
    np.testing.assert_allclose(ps.default_target[0, 0], [8, 12], atol=1e-5)
    assert actions[0, 0] == 2  # (-2, -8): south


@pytest.mark.parametrize("offset,action", [((3, 3), 0), ((3, -3), 1), ((-3, -3), 2), ((-3, 3), 0), ((-3, 0), 3), ((0, 0), 0)])
def test_move_ties_go_north_east_south_west(world, make_state, offset, action):
    enemy = HeuristicPolicy(world, team=1)
    state = make_state(world, [[2, 2], [3, 2], [2, 3], [20, 16]] + FAR)
    target = np.asarray([[[20 + offset[0], 16 + offset[1]], [0, 0], [0, 0]]], dtype=np.float32)
    ps = HeuristicPolicyState(target, np.full((1, 3), -1))
    if offset == (0, 0):
        ps.last_attacked_enemy[0, 0] = 2  # not the initial state, so the target is kept
    actions, _ = decide(world, enemy, state, ps)
    assert actions[0, 0] == action


def test_chase_target_is_uniform_over_visible_units(world, make_state):
    enemy = HeuristicPolicy(world, team=1)
    # enemy 0 at (20, 16) sees ally 0 north (+7 y) and ally 1 south (-7 y), out of range; ally 2 invisible
    state = make_state(world, [[20, 23], [20, 9], [2, 2], [20, 16]] + FAR)
    obs = world.get_obs(state, team=1)
    batch = 2000
    actions, _ = enemy(np.repeat(obs, batch, 0), enemy.initial_state(batch), RNG(0))
    counts = np.bincount(actions[:, 0], minlength=8)
    assert set(np.flatnonzero(counts)) == {0, 2}
    assert abs(counts[0] / batch - 0.5) < 0.05


def test_never_stops_and_shoot_false_only_moves(world, make_state):
    state = make_state(world, [[16, 16], [20, 13], [5, 5], [20, 16]] + FAR)
    actions, _ = decide(world, HeuristicPolicy(world, team=1, shoot=False), state)
    assert actions[0, 0] in (0, 1, 2, 3)
    rollout_world = SMAXWorld("3m")
    rng = RNG(1)
    allies, enemies = HeuristicPolicy(rollout_world, 0), HeuristicPolicy(rollout_world, 1)
    s = rollout_world.reset(rng, 16)
    pa, pe = allies.initial_state(16), enemies.initial_state(16)
    for _ in range(20):
        a, pa = allies(rollout_world.get_obs(s, 0), pa, rng)
        e, pe = enemies(rollout_world.get_obs(s, 1), pe, rng)
        assert not (a == 4).any() and not (e == 4).any()
        s, _, _ = rollout_world.step(s, np.concatenate([a, e], 1), rng)


def test_random_attack_mode_is_uniform_over_shootable(world, make_state):
    enemy = HeuristicPolicy(world, team=1, attack_mode="random")
    state = make_state(world, [[16, 16], [20, 13], [5, 5], [20, 16]] + FAR)
    batch = 2000
    obs = np.repeat(world.get_obs(state, team=1), batch, 0)
    actions, ps = enemy(obs, enemy.initial_state(batch), RNG(0))
    counts = np.bincount(actions[:, 0], minlength=8)
    assert set(np.flatnonzero(counts)) == {6, 7}
    assert abs(counts[6] / batch - 0.5) < 0.05
    np.testing.assert_array_equal(ps.last_attacked_enemy[:, 0], actions[:, 0] - 5)


def test_bad_arguments(world):
    with pytest.raises(ValueError, match="attack_mode"):
        HeuristicPolicy(world, team=1, attack_mode="weakest")
    with pytest.raises(ValueError, match="team"):
        HeuristicPolicy(world, team=2)
    policy = HeuristicPolicy(world, team=1)
    with pytest.raises(ValueError, match="obs must have shape"):
        policy(np.zeros((2, 3, 74), np.float32), policy.initial_state(2), RNG(0))
