"""The paper's Tag (MPEFacmacTagEnv): observation layout and view masks, rewards, the scripted
prey inside the mpe2 world, seeding, batching, config, and statistics against JaxMARL's."""
from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
import yaml

from envs import REGISTRY
from envs.mpe_facmac_tag import N_PREDATORS, FacmacTagScenario, MPEFacmacTagEnv
from test_mpe import rollout

CONFIG = Path(__file__).resolve().parents[2] / "config" / "envs" / "mpe_facmac_tag.yaml"
T = 25


def place(world, predators, prey, landmarks=((-0.9, -0.9), (-0.9, 0.9)), velocities=None):
    """Put the entities of an mpe2 world where the test wants them (velocities default to 0)."""
    positions = [*predators, prey, *landmarks]
    velocities = [(0.0, 0.0)] * len(positions) if velocities is None else velocities
    for entity, pos, vel in zip(world.entities, positions, velocities):
        entity.state.p_pos = np.array(pos, dtype=np.float64)
        entity.state.p_vel = np.array(vel, dtype=np.float64)


def observe(variant, predators, prey, landmarks, agent=0, velocities=None):
    scenario = FacmacTagScenario(variant, view_radius=1.5)
    world = scenario.make_world()
    place(world, predators, prey, landmarks, velocities)
    return scenario.observation(world.agents[agent], world)


# Predator 0 at the origin; predator 1 at distance 1.5 exactly (seen: <=), predator 2 beyond.
PREDATORS = [(0.0, 0.0), (1.5, 0.0), (0.0, -1.6)]
LANDMARKS = [(0.3, 0.4), (-1.2, 1.2)]


def test_facmac_masks_each_entity_beyond_the_view_radius():
    vel = [(0.1, 0.2), (0.0, 0.0), (0.0, 0.0), (0.5, -0.5), (0.0, 0.0), (0.0, 0.0)]
    seen_prey = observe("facmac", PREDATORS, (0.6, 0.8), LANDMARKS, velocities=vel)
    np.testing.assert_allclose(seen_prey, [0.1, 0.2, 0.0, 0.0,  # own velocity, own position
                                           0.3, 0.4, 0.0, 0.0,  # landmark 1 at 1.70: hidden
                                           1.5, 0.0, 0.0, 0.0,  # predator 2 at 1.6: hidden
                                           0.6, 0.8, 0.5, -0.5])  # the prey and its velocity
    hidden_prey = observe("facmac", PREDATORS, (1.2, 1.2), LANDMARKS, velocities=vel)
    np.testing.assert_allclose(hidden_prey[12:], [0.0, 0.0, 0.0, 0.0])


def test_jaxmarl_masks_whole_groups_by_the_norm_of_their_flattened_offsets():
    # Landmarks: sqrt(0.5^2 + 1.7^2) = 1.77 > 1.5 -> both hidden, though landmark 0 is at 0.5.
    # Others: predators at 1.5 and 1.6 already make the group norm 2.19 -> all hidden.
    obs = observe("jaxmarl", PREDATORS, (0.6, 0.8), LANDMARKS)
    np.testing.assert_array_equal(obs[4:], np.zeros(12))
    # Everyone close: the group norms are below 1.5, and every slot is seen.
    near = observe("jaxmarl", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5)], (0.3, 0.3), [(0.2, 0.2), (-0.6, 0.6)])
    np.testing.assert_allclose(near[4:14], [0.2, 0.2, -0.6, 0.6, 0.5, 0.0, 0.0, 0.5, 0.3, 0.3])


def test_the_prey_observes_predators_and_a_zero_velocity_slot():
    obs = observe("facmac", [(0.5, 0.0), (0.0, 0.5), (2.0, 2.0)], (0.0, 0.0), LANDMARKS, agent=N_PREDATORS,
                  velocities=[(0.0, 0.0)] * 3 + [(0.3, 0.3)] + [(0.0, 0.0)] * 2)
    np.testing.assert_allclose(obs, [0.3, 0.3, 0.0, 0.0, 0.3, 0.4, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])


def test_shapes_state_and_env_info():
    env = MPEFacmacTagEnv(batch_size=2)
    env.reset(seed=0)
    assert env.get_obs().shape == (2, 3, 16) and env.get_obs().dtype == np.float32
    assert env.get_state().shape == (2, 64)
    np.testing.assert_array_equal(env.get_state()[:, :48].reshape(2, 3, 16), env.get_obs())
    assert env.get_avail_actions().shape == (2, 3, 5) and env.get_avail_actions().all()
    info = env.get_env_info()
    assert (info["n_agents"], info["n_actions"], info["obs_shape"], info["state_shape"], info["episode_limit"]) == (
        3, 5, 16, 64, 25)
    assert info["agent_names"] == ["adversary_0", "adversary_1", "adversary_2"]


def reset_and_place(variant, predators, prey, landmarks=((-0.9, -0.9), (-0.9, 0.9))):
    env = MPEFacmacTagEnv(batch_size=1, variant=variant)
    env.reset(seed=0)
    world = env.envs[0].unwrapped.world
    place(world, predators, prey, landmarks)
    return env, world


@pytest.mark.parametrize("variant", ["jaxmarl", "facmac"])
def test_team_reward_is_30_per_predator_prey_contact(variant):
    # Predators 0 and 1 touch the prey (0.1 and 0.12 < 0.075 + 0.05); predator 2 does not.
    # Positions move by the old velocity (0) first, so the contacts hold when the reward is taken.
    env, _ = reset_and_place(variant, [(0.1, 0.0), (0.0, -0.12), (0.0, 0.13)], (0.0, 0.0))
    reward, terminated, info = env.step(np.zeros((1, 3), dtype=np.int64))
    assert reward.tolist() == [60.0] and reward.dtype == np.float32
    assert not terminated[0] and not info["truncated"][0]
    # No contact, and the prey's own boundary penalty (it stands at x = 0.95) is not counted.
    env, _ = reset_and_place(variant, [(0.5, 0.0), (0.0, -0.5), (0.0, 0.5)], (0.95, 0.0))
    assert env.step(np.zeros((1, 3), dtype=np.int64))[0].tolist() == [0.0]


def test_facmac_prey_in_the_world_runs_from_a_nearby_predator():
    env, world = reset_and_place("facmac", [(0.3, 0.0), (-0.2, 0.9), (0.9, 0.9)], (0.0, 0.0))
    env.step(np.zeros((1, 3), dtype=np.int64))
    prey_vel = world.agents[N_PREDATORS].state.p_vel
    # Force = a unit-disc point, unscaled by accel: dv = u * dt with |u| <= 1.
    assert prey_vel[0] < -0.08 and np.linalg.norm(prey_vel) <= 0.1 + 1e-12


def test_jaxmarl_prey_in_the_world_moves_by_the_last_predators_draw():
    # The last predator is more than 1.15 from the others, so only candidates within 0.15 of it
    # are kept: the prey, wherever it is, steps by less than 0.15 * dt, or not at all.
    speeds = []
    for seed in range(10):
        env, world = reset_and_place("jaxmarl", [(-0.9, 0.7), (0.9, 0.7), (0.0, -0.6)], (0.6, -0.6))
        env.envs[0].unwrapped.scenario.rng = np.random.default_rng(seed)
        env.step(np.zeros((1, 3), dtype=np.int64))
        speeds.append(np.linalg.norm(world.agents[N_PREDATORS].state.p_vel))
    assert max(speeds) < 0.015 and np.mean(np.array(speeds) > 0) > 0.5


@pytest.mark.parametrize("variant", ["jaxmarl", "facmac"])
def test_seeded_episodes_repeat_and_env_b_does_not_depend_on_batch_size(variant):
    actions = np.random.default_rng(0).integers(0, 5, size=(T, 3, 3))
    obs3, rew3 = rollout(MPEFacmacTagEnv(batch_size=3, variant=variant), 5, actions)
    again, rew_again = rollout(MPEFacmacTagEnv(batch_size=3, variant=variant), 5, actions)
    np.testing.assert_array_equal(obs3, again)
    np.testing.assert_array_equal(rew3, rew_again)
    obs1, rew1 = rollout(MPEFacmacTagEnv(batch_size=1, variant=variant), 5, actions[:, :1])
    np.testing.assert_array_equal(obs3[:, :1], obs1)
    np.testing.assert_array_equal(rew3[:, :1], rew1)
    assert not np.array_equal(obs3[:, 0], obs3[:, 1])
    other, _ = rollout(MPEFacmacTagEnv(batch_size=3, variant=variant), 6, actions)
    assert not np.array_equal(obs3[0], other[0])


def test_the_prey_draws_from_the_generator_that_pettingzoo_reset_seeds():
    env = MPEFacmacTagEnv(batch_size=1)
    for seed in (3, 4):
        env.reset(seed=seed)
        raw = env.envs[0].unwrapped
        assert raw.scenario.rng is raw.np_random


def test_episodes_end_by_truncation_after_max_cycles():
    env = MPEFacmacTagEnv(batch_size=2, max_cycles=3)
    env.reset(seed=1)
    for t in range(3):
        _, terminated, info = env.step(np.ones((2, 3), dtype=np.int64))
        assert terminated.tolist() == [t == 2] * 2 and info["truncated"].tolist() == [t == 2] * 2


def test_config_builds_through_the_registry():
    config = yaml.safe_load(CONFIG.read_text())
    assert config["env"] == "mpe_facmac_tag"
    params = set(inspect.signature(MPEFacmacTagEnv.__init__).parameters) - {"self", "batch_size", "unknown"}
    assert set(config["env_args"]) == params
    env = REGISTRY["mpe_facmac_tag"](batch_size=2, **config["env_args"])
    assert isinstance(env, MPEFacmacTagEnv) and (env.variant, env.view_radius) == ("jaxmarl", 1.5)
    assert (config["t_max"], config["buffer_size"], config["rnn_hidden_dim"]) == (2050000, 5000, 64)
    assert "mpe_tag" not in REGISTRY and "mpe_tag_flee" in REGISTRY


def test_bad_env_args_are_rejected_by_name():
    with pytest.raises(TypeError, match=r"unknown env_args \['n_agents'\]; valid keys are \['variant', 'view_radius'"):
        MPEFacmacTagEnv(batch_size=1, n_agents=3)
    with pytest.raises(ValueError, match="variant must be one of \\['jaxmarl', 'facmac'\\], got 'pz'"):
        MPEFacmacTagEnv(batch_size=1, variant="pz")
    for radius in (0, -1.5, "far", True, float("nan")):
        with pytest.raises(ValueError, match="view_radius must be a number > 0"):
            MPEFacmacTagEnv(batch_size=1, view_radius=radius)
    with pytest.raises(ValueError, match="max_cycles"):
        MPEFacmacTagEnv(batch_size=1, max_cycles=0)
    # An infinite radius is full observability: nothing is hidden at the start.
    env = MPEFacmacTagEnv(batch_size=4, view_radius=float("inf"))
    env.reset(seed=2)
    assert np.all(env.get_obs()[:, :, 4:14] != 0.0)


# JaxMARL 0.2.0's SimpleFacmacMPE3a under the chaser below, 2000 25-step episodes: mean and
# standard error per statistic, from benchmarks/compare_facmac_tag.py (docs/envs.md has the run).
JAXMARL_CHASER = {
    "capture rate": (0.985, 0.0027),
    "team return": (201.1, 1.9),
    "prey speed": (0.2891, 0.0026),
    "landmarks hidden": (0.4808, 0.0067),
    "prey hidden": (0.2988, 0.0049),
}


def test_chaser_statistics_match_jaxmarl():
    """200 episodes of the jaxmarl variant against the vendored numbers, within 4 combined SE."""
    env = MPEFacmacTagEnv(batch_size=50)
    worlds = [e.unwrapped.world for e in env.envs]
    per_episode = {name: [] for name in JAXMARL_CHASER}
    for batch in range(4):
        env.reset(seed=100 + batch)
        obs, ret, captured, speed = [env.get_obs()], 0.0, False, 0.0
        for _ in range(T):
            pos = np.array([[a.state.p_pos for a in w.agents] for w in worlds])
            offsets = pos[:, N_PREDATORS:N_PREDATORS + 1] - pos[:, :N_PREDATORS]
            # Each predator moves along the larger axis of its offset to the prey (true positions).
            along_x = np.abs(offsets[..., 0]) >= np.abs(offsets[..., 1])
            actions = np.where(along_x, np.where(offsets[..., 0] > 0, 2, 1), np.where(offsets[..., 1] > 0, 4, 3))
            reward = env.step(actions)[0]
            ret, captured = ret + reward, captured | (reward > 0)
            speed = speed + np.array([np.linalg.norm(w.agents[N_PREDATORS].state.p_vel) for w in worlds]) / T
            obs.append(env.get_obs())
        obs = np.stack(obs, axis=1)
        per_episode["capture rate"] += list(captured)
        per_episode["team return"] += list(ret)
        per_episode["prey speed"] += list(speed)
        per_episode["landmarks hidden"] += list(np.all(obs[..., 4:8] == 0, axis=-1).mean(axis=(1, 2)))
        per_episode["prey hidden"] += list(np.all(obs[..., 12:14] == 0, axis=-1).mean(axis=(1, 2)))
    for name, (theirs, their_se) in JAXMARL_CHASER.items():
        x = np.array(per_episode[name], dtype=np.float64)
        se = np.hypot(x.std(ddof=1) / np.sqrt(len(x)), their_se)
        assert abs(x.mean() - theirs) < 4 * se, f"{name}: ours {x.mean():.4g} vs JaxMARL {theirs} (4 SE = {4 * se:.3g})"
