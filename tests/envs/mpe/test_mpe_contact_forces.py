"""contact_forces: mpe2's contact forces of a world step, vectorised, bit for bit mpe2's."""
from __future__ import annotations

import numpy as np
import pytest
from mpe2._mpe_utils.core import World

from envs.mpe import MPEFacmacTagEnv, MPESpreadEnv, MPETagEnv
from envs.mpe.contact_forces import colliding_pairs, contact_forces

ENVS = {
    # spread: landmarks do not collide; tag: landmarks collide but do not move.
    "spread": lambda: MPESpreadEnv(batch_size=1),
    "tag_flee": lambda: MPETagEnv(batch_size=1),
    "facmac_tag": lambda: MPEFacmacTagEnv(batch_size=1),
}


def world_of(name: str):
    env = ENVS[name]()
    env.reset(seed=0)
    return env.envs[0].unwrapped.world


def random_forces(world, rng: np.random.Generator) -> list:
    """An action-force list as mpe2's step has it before the contact forces: arrays for agents,
    None for landmarks."""
    return [rng.normal(size=2) if i < len(world.agents) else None for i in range(len(world.entities))]


def assert_same_forces(ours: list, mpe2: list) -> None:
    assert [f is None for f in ours] == [f is None for f in mpe2]
    for a, b in zip(ours, mpe2):
        if a is not None:
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)  # bit for bit, not within a tolerance


@pytest.mark.parametrize("name", ENVS)
def test_forces_equal_mpe2s_on_crowded_random_worlds(name):
    world = world_of(name)
    rng = np.random.default_rng(0)
    touching = 0
    for _ in range(200):
        for e in world.entities:  # a small box, so that most entities overlap some other one
            e.state.p_pos = rng.uniform(-0.3, 0.3, size=2)
        forces = random_forces(world, rng)
        ours = contact_forces(world, colliding_pairs(world), list(forces))
        assert_same_forces(ours, World.apply_environment_force(world, list(forces)))
        touching += any(a is not None and not np.allclose(a, f) for a, f in zip(ours, forces) if f is not None)
    assert touching > 100  # contacts moved agents in most of the worlds


@pytest.mark.parametrize("name", ["spread", "tag_flee"])
def test_an_entity_with_no_force_yet_gets_the_contact_force_alone(name):
    world = world_of(name)
    rng = np.random.default_rng(1)
    forces = [None] * len(world.entities)
    for e in world.entities:
        e.state.p_pos = rng.uniform(-0.1, 0.1, size=2)
    ours = contact_forces(world, colliding_pairs(world), list(forces))
    assert_same_forces(ours, World.apply_environment_force(world, list(forces)))


@pytest.mark.parametrize("name", ["tag_flee", "facmac_tag"])
def test_tag_envs_step_as_with_mpe2s_own_contact_forces(name):
    """The same seeded episodes with the worlds' own mpe2 method put back: identical states."""
    ours, theirs = ENVS[name](), ENVS[name]()
    for env in theirs.envs:
        del env.unwrapped.world.apply_environment_force  # the class's method, mpe2's
    rng = np.random.default_rng(2)
    for seed in range(3):
        ours.reset(seed=seed)
        theirs.reset(seed=seed)
        for _ in range(25):
            actions = rng.integers(0, 5, size=(1, ours.n_agents))
            reward, ended, _ = ours.step(actions)
            reward_theirs, ended_theirs, _ = theirs.step(actions)
            np.testing.assert_array_equal(ours.get_state(), theirs.get_state())
            np.testing.assert_array_equal(reward, reward_theirs)
            np.testing.assert_array_equal(ended, ended_theirs)
