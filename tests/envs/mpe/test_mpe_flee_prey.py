"""The scripted tag prey: decisions in hand-built situations and its lookahead vs mpe2 physics."""
from __future__ import annotations

import numpy as np
import pytest
from mpe2 import simple_tag_v3

from envs.mpe.flee_prey import MOVES, FleePolicy, PreyPhysics, flee_actions, move_steps

PHYS = PreyPhysics(accel=4.0, max_speed=1.3)  # mpe2 simple_tag's prey
NOOP, LEFT, RIGHT, DOWN, UP = range(5)


def decide(prey: tuple, predators: list, prey_vel: tuple = (0.0, 0.0), pred_vel: list | None = None) -> int:
    """One env: the prey at ``prey`` with predators at ``predators`` [P, 2]."""
    predators = np.asarray(predators, dtype=np.float64)
    offset = np.asarray(prey, dtype=np.float64) - predators
    pred_vel = np.zeros_like(predators) if pred_vel is None else np.asarray(pred_vel, dtype=np.float64)
    prey_vel = np.asarray(prey_vel, dtype=np.float64)
    return int(flee_actions(offset[None], prey_vel[None], pred_vel[None], PHYS)[0])


@pytest.mark.parametrize(
    ("predator", "expected"),
    [
        ((-0.5, 0.0), RIGHT),
        ((0.5, 0.0), LEFT),
        ((0.0, -0.5), UP),
        ((0.0, 0.5), DOWN),
        ((0.4, 0.3), LEFT),
    ],
)
def test_flees_directly_away_from_a_single_predator(predator, expected):
    assert decide((0.0, 0.0), [predator]) == expected


def test_flees_the_nearest_predator_not_the_farther_ones():
    # Nearest is left at 0.3; moving right keeps it farthest even though another waits at 0.6.
    assert decide((0.0, 0.0), [(-0.3, 0.0), (0.6, 0.0), (0.0, 2.0)]) == RIGHT
    assert decide((0.0, 0.0), [(-0.6, 0.0), (0.3, 0.0), (0.0, 2.0)]) == LEFT


def test_ties_go_to_the_lowest_action_index():
    # Left and below at the same distance: right and up score exactly the same; right wins.
    assert decide((0.0, 0.0), [(-0.5, 0.0), (0.0, -0.5)]) == RIGHT
    # Surrounded symmetrically: every move approaches someone, so staying put is best.
    assert decide((0.0, 0.0), [(-0.5, 0.0), (0.5, 0.0), (0.0, -0.5), (0.0, 0.5)]) == NOOP


def test_lookahead_uses_the_prey_and_predator_velocities():
    predators = [(-0.3, 0.0), (0.3, 0.0)]
    assert decide((0.0, 0.0), predators) == DOWN  # up and down tie; the lower index wins
    # Predator 1 races in from the right and becomes the nearest, so the prey goes left.
    assert decide((0.0, 0.0), predators, pred_vel=[(0.0, 0.0), (-1.0, 0.0)]) == LEFT
    # With upward momentum, pushing up again ends farthest from both; likewise downward.
    assert decide((0.0, 0.0), predators, prey_vel=(0.0, 1.0)) == UP
    assert decide((0.0, 0.0), predators, prey_vel=(0.0, -1.0)) == DOWN
    # Diving at full speed towards a predator below: braking (up) beats every other move.
    assert decide((0.0, 0.0), [(0.0, -0.5)], prey_vel=(0.0, -1.3)) == UP


def test_batch_decisions_equal_one_env_at_a_time():
    rng = np.random.default_rng(0)
    B, P = 64, 3
    offset, prey_vel = rng.uniform(-1, 1, (B, P, 2)), rng.uniform(-1, 1, (B, 2))
    pred_vel = rng.uniform(-1, 1, (B, P, 2))
    batched = flee_actions(offset, prey_vel, pred_vel, PHYS)
    single = [
        flee_actions(offset[b : b + 1], prey_vel[b : b + 1], pred_vel[b : b + 1], PHYS)[0] for b in range(B)
    ]
    np.testing.assert_array_equal(batched, single)
    assert batched.shape == (B,) and len(set(batched.tolist())) > 1


def test_policy_on_the_tag_observation_layout_equals_plain_arrays():
    """The env's FleePolicy reads [B, 3 * 16] predator obs rows; same decisions as flee_actions."""
    rng = np.random.default_rng(2)
    B, P, D = 256, 3, 16
    obs = rng.uniform(-1, 1, (B, P, D)).astype(np.float32)
    obs[:, :, -2:] = obs[:, :1, -2:]  # every predator sees the same prey velocity
    policy = FleePolicy(P * D, [j * D + 12 for j in range(P)], [j * D for j in range(P)], D - 2, PHYS)
    expected = flee_actions(obs[:, :, 12:14], obs[:, 0, -2:], obs[:, :, 0:2], PHYS)
    np.testing.assert_array_equal(policy(obs.reshape(B, -1)), expected)


def brute_force(offset: np.ndarray, prey_vel: np.ndarray, pred_vel: np.ndarray) -> int:
    """The policy written out per move with mpe2's own update order, for comparison."""
    best, best_dist = 0, -np.inf
    for k, direction in enumerate(MOVES):
        v1 = np.asarray(prey_vel) * 0.75 + direction * 4.0 * 0.1
        speed = np.sqrt(np.sum(np.square(v1)))
        if speed > 1.3:
            v1 = v1 / speed * 1.3
        prey = np.asarray(prey_vel) * 0.1 + v1 * 0.1  # relative to the current prey position
        predators = [-o + w * 0.1 + w * 0.75 * 0.1 for o, w in zip(offset, pred_vel)]
        dists = [np.linalg.norm(prey - q) for q in predators]
        if min(dists) > best_dist:
            best, best_dist = k, min(dists)
    return best


def test_policy_equals_a_brute_force_loop():
    rng = np.random.default_rng(1)
    for _ in range(200):
        offset, pred_vel = rng.uniform(-1, 1, (3, 2)), rng.uniform(-1, 1, (3, 2))
        prey_vel = rng.uniform(-1.3, 1.3, 2)
        got = flee_actions(offset[None], prey_vel[None], pred_vel[None], PHYS)[0]
        assert got == brute_force(offset, prey_vel, pred_vel)


@pytest.mark.parametrize(
    ("prey_vel", "move"), [((0.0, 0.0), UP), ((1.3, 0.0), RIGHT), ((1.3, 0.0), LEFT), ((-0.4, 0.9), DOWN)]
)
def test_displacement_matches_mpe2_physics_two_steps_ahead(prey_vel, move):
    """Take ``move`` then no-op in a real mpe2 world with nothing in contact; compare positions."""
    env = simple_tag_v3.parallel_env(max_cycles=25, continuous_actions=False)
    env.reset(seed=0)
    world = env.unwrapped.world
    for i, entity in enumerate(world.entities):
        entity.state.p_pos = np.array([5.0 * i, 0.0])
        entity.state.p_vel = np.zeros(2)
    prey, predator = world.agents[3].state, world.agents[1].state
    prey.p_vel = np.array(prey_vel, dtype=np.float64)
    predator.p_vel = np.array([0.6, -0.8])
    start, pred_start = prey.p_pos.copy(), predator.p_pos.copy()
    names = env.possible_agents
    env.step({name: (move if name == "agent_0" else NOOP) for name in names})
    env.step({name: NOOP for name in names})
    vel = np.array([prey_vel])
    expected = vel[0] * 0.1 + move_steps(vel * 0.75, PHYS)[0, move]
    np.testing.assert_allclose(prey.p_pos - start, expected, rtol=0, atol=1e-12)
    # Predators drift with zero control: q + w*dt*(2 - damping).
    np.testing.assert_allclose(predator.p_pos - pred_start, np.array([0.6, -0.8]) * 0.1 * 1.75, atol=1e-12)
