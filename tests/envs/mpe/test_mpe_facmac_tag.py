"""The paper's Tag (MPEFacmacTagEnv): observation layout and view masks, rewards and the
team_reward / learners / max_cycles options, the scripted prey inside the mpe2 world, FACMAC's
integration order, seeding and exact repetition under every option, batching, config, and
statistics against JaxMARL's. The sources' own vectors: test_mpe_facmac_tag_vectors.py."""
from __future__ import annotations

import inspect
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from envs import REGISTRY
from envs.mpe.facmac_tag import N_PREDATORS, FacmacTagScenario, MPEFacmacTagEnv, integrate_velocity_first
from test_mpe_batch_env import rollout

CONFIG = Path(__file__).resolve().parents[3] / "config" / "envs" / "mpe_facmac_tag.yaml"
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


@pytest.mark.parametrize(("env_args", "n_agents", "state_dim", "limit"), [
    ({}, 3, 64, 25),
    ({"learners": "all_agents", "max_cycles": 26}, 4, 64, 26),
    ({"variant": "facmac"}, 3, 48, 25),
    ({"variant": "facmac", "learners": "all_agents"}, 4, 48, 25),
])
def test_shapes_state_and_env_info(env_args, n_agents, state_dim, limit):
    env = MPEFacmacTagEnv(batch_size=2, **env_args)
    env.reset(seed=0)
    assert env.get_obs().shape == (2, n_agents, 16) and env.get_obs().dtype == np.float32
    assert env.get_state().shape == (2, state_dim) and env.get_state().flags.c_contiguous
    # The state is every agent's observation in agent order (jaxmarl: the prey's too; facmac: the
    # predators' only), so the learners' observations are its first columns whatever it holds.
    shared = min(n_agents, state_dim // 16)
    np.testing.assert_array_equal(env.get_state()[:, : 16 * shared].reshape(2, shared, 16), env.get_obs()[:, :shared])
    assert env.get_avail_actions().shape == (2, n_agents, 5) and env.get_avail_actions().all()
    info = env.get_env_info()
    assert (info["n_agents"], info["n_actions"], info["obs_shape"], info["state_shape"], info["episode_limit"]) == (
        n_agents, 5, 16, state_dim, limit)
    assert info["agent_names"] == ["adversary_0", "adversary_1", "adversary_2", "agent_0"][:n_agents]


def reset_and_place(variant, predators, prey, landmarks=((-0.9, -0.9), (-0.9, 0.9)), **env_args):
    env = MPEFacmacTagEnv(batch_size=1, variant=variant, **env_args)
    env.reset(seed=0)
    world = env.envs[0].unwrapped.world
    place(world, predators, prey, landmarks)
    return env, world


def test_team_reward_is_30_per_predator_prey_contact():
    # Predators 0 and 1 touch the prey (0.1 and 0.12 < 0.075 + 0.05); predator 2 does not.
    # Positions move by the old velocity (0) first, so the contacts hold when the reward is taken.
    # (Under "facmac" the contact force moves them first, apart; its rewards are checked against
    # FACMAC's own vectors in test_mpe_facmac_tag_vectors.py.)
    env, _ = reset_and_place("jaxmarl", [(0.1, 0.0), (0.0, -0.12), (0.0, 0.13)], (0.0, 0.0))
    reward, terminated, info = env.step(np.zeros((1, 3), dtype=np.int64))
    assert reward.tolist() == [60.0] and reward.dtype == np.float32
    assert not terminated[0] and not info["truncated"][0]
    # No contact, and the prey's own boundary penalty (it stands at x = 0.95) is not counted.
    for variant in ("jaxmarl", "facmac"):
        env, _ = reset_and_place(variant, [(0.5, 0.0), (0.0, -0.5), (0.0, 0.5)], (0.95, 0.0))
        assert env.step(np.zeros((1, 3), dtype=np.int64))[0].tolist() == [0.0]


@pytest.mark.parametrize(("team_reward", "expected"), [
    ("predators", 30.0),  # 3 predators x 10 for the one contact
    ("one_predator", 10.0),  # FACMAC's reward[0]
    ("all_agents", 20.0 - 0.5),  # + the prey's -10 and its boundary penalty (0.95 - 0.9) * 10
])
def test_team_reward_options_on_one_contact_at_the_boundary(team_reward, expected):
    # Predator 0 touches the prey, which stands at x = 0.95 (penalty 0.5); the others are far.
    env, _ = reset_and_place("jaxmarl", [(0.85, 0.0), (0.0, -0.5), (0.0, 0.5)], (0.95, 0.0), team_reward=team_reward)
    reward = env.step(np.zeros((1, 3), dtype=np.int64))[0]
    np.testing.assert_allclose(reward, [expected], rtol=1e-6)


def contacts_in_world(world) -> int:
    """The (predator, prey) pairs of ``world`` closer than their radii's sum, counted directly."""
    prey = world.agents[N_PREDATORS]
    return sum(np.linalg.norm(p.state.p_pos - prey.state.p_pos) < p.size + prey.size
               for p in world.agents[:N_PREDATORS])


def chase(env, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One episode of chasers in ``env``: (reward [T, B], prey_contacts [T, B], the direct count
    of contacts in each world after each step [T, B])."""
    env.reset(seed=seed)
    worlds = [e.unwrapped.world for e in env.envs]
    rewards, contacts, counted = [], [], []
    for _ in range(T):
        reward, _, info = env.step(chaser_actions(worlds))
        assert set(info["episode_stats"]) == {"prey_contacts"}
        rewards.append(reward)
        contacts.append(info["episode_stats"]["prey_contacts"])
        counted.append([contacts_in_world(w) for w in worlds])
    return np.array(rewards), np.array(contacts), np.array(counted)


@pytest.mark.parametrize("variant", ["jaxmarl", "facmac"])
def test_prey_contacts_count_the_contacts_and_are_the_same_under_every_team_reward(variant):
    """The shared yardstick: prey_contacts of a step is the number of predators touching the prey
    after it, the same under every team_reward, and rebuilds the returns of the two team rewards
    that are pure contact counts (30 and 10 per contact)."""
    runs = {tr: chase(MPEFacmacTagEnv(batch_size=8, variant=variant, team_reward=tr), seed=3)
            for tr in ("predators", "one_predator", "all_agents")}
    rewards, contacts, counted = runs["predators"]
    np.testing.assert_array_equal(contacts, counted)
    assert contacts.max() >= 2 and (contacts == 0).any()  # steps with no, one and several contacts
    for _, other_contacts, _ in runs.values():
        np.testing.assert_array_equal(other_contacts, contacts)
    per_episode = contacts.sum(axis=0)
    np.testing.assert_array_equal(per_episode * 30, rewards.astype(np.float64).sum(axis=0))
    np.testing.assert_array_equal(per_episode * 10, runs["one_predator"][0].astype(np.float64).sum(axis=0))
    # all_agents' return is no multiple of it: the prey's boundary penalty is in it.
    assert not np.array_equal(per_episode * 20, runs["all_agents"][0].astype(np.float64).sum(axis=0))


def test_prey_contacts_of_an_ended_episode_are_zero():
    env, _ = reset_and_place("jaxmarl", [(0.1, 0.0), (0.0, -0.12), (0.0, 0.13)], (0.0, 0.0), max_cycles=1)
    info = env.step(np.zeros((1, 3), dtype=np.int64))[2]
    assert info["episode_stats"]["prey_contacts"].tolist() == [2.0]
    info = env.step(np.zeros((1, 3), dtype=np.int64))[2]  # ended: still touching, counts nothing
    assert info["episode_stats"]["prey_contacts"].tolist() == [0.0]


@pytest.mark.parametrize(("name", "env_args"), [("mpe_spread", {}), ("mpe_tag_flee", {}), ("smax", {"map_name": "3m"})])
def test_the_other_envs_report_no_episode_stats(name, env_args):
    env = REGISTRY[name](batch_size=2, **env_args)
    env.reset(seed=0)
    actions = np.argmax(env.get_avail_actions(), axis=-1)
    assert "episode_stats" not in env.step(actions)[2]


def test_learners_all_agents_hand_the_prey_to_the_learner_and_ignore_its_action():
    runs = []
    for prey_move in (0, 1, 4):
        env = MPEFacmacTagEnv(batch_size=2, learners="all_agents")
        actions = np.random.default_rng(3).integers(0, 5, size=(T, 2, 4))
        actions[..., 3] = prey_move
        runs.append(rollout(env, 8, actions))
    for obs, reward in runs[1:]:
        np.testing.assert_array_equal(obs, runs[0][0])
        np.testing.assert_array_equal(reward, runs[0][1])
    # Its observation is the prey's 16 entries (zero velocity slot), the state's last quarter.
    env = MPEFacmacTagEnv(batch_size=2, learners="all_agents")
    env.reset(seed=1)
    np.testing.assert_array_equal(env.get_obs()[:, 3], env.get_state()[:, 48:])
    np.testing.assert_array_equal(env.get_obs()[:, 3, 14:], 0.0)
    # Its action is validated like any other.
    with pytest.raises(ValueError, match="env 1, agent 3: action 5 is out of range"):
        env.step(np.array([[0, 0, 0, 0], [0, 0, 0, 5]]))


def test_facmac_variant_moves_with_the_new_velocity():
    # Far from everything, predator 0 pushes right from rest: FACMAC's world moves it in the same
    # step, by v * dt = (3 * dt) * dt; mpe2's (the jaxmarl variant) only one step later.
    moved = {}
    for variant in ("jaxmarl", "facmac"):
        env, world = reset_and_place(variant, [(0.0, 0.0), (3.0, 3.0), (-3.0, 3.0)], (3.0, -3.0),
                                     landmarks=((-3.0, -3.0), (5.0, 5.0)))
        env.step(np.array([[2, 0, 0]]))
        moved[variant] = world.agents[0].state.p_pos[0]
        np.testing.assert_allclose(world.agents[0].state.p_vel, [0.3, 0.0], atol=1e-12)
    assert moved["jaxmarl"] == 0.0
    np.testing.assert_allclose(moved["facmac"], 0.03, rtol=1e-12)


def test_integrate_velocity_first_clips_to_the_speed_limit_before_moving():
    env, world = reset_and_place("facmac", [(0.0, 0.0), (3.0, 3.0), (-3.0, 3.0)], (3.0, -3.0),
                                 landmarks=((-3.0, -3.0), (5.0, 5.0)))
    predator = world.agents[0]
    predator.state.p_vel = np.array([0.9, 0.9])
    forces = [np.array([20.0, 0.0])] + [None] * (len(world.entities) - 1)
    integrate_velocity_first(world, forces)
    # v = 0.9 * 0.75 + (2, 0) = (2.675, 0.675), clipped to speed 1.0, then p = v * dt.
    v = np.array([2.675, 0.675]) / np.hypot(2.675, 0.675)
    np.testing.assert_allclose(predator.state.p_vel, v, rtol=1e-12)
    np.testing.assert_allclose(predator.state.p_pos, v * 0.1, rtol=1e-12)
    # Landmarks (immovable) and entities without a force only coast and damp.
    np.testing.assert_array_equal(world.landmarks[0].state.p_pos, [-3.0, -3.0])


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


OPTION_SETS = [
    {"variant": "jaxmarl"},
    {"variant": "facmac"},
    {"variant": "jaxmarl", "team_reward": "all_agents", "learners": "all_agents", "max_cycles": 26},
    {"variant": "facmac", "team_reward": "one_predator"},
    {"variant": "facmac", "team_reward": "all_agents", "learners": "all_agents", "max_cycles": 26},
]


def states_of(env, seed, actions):
    """(obs [T+1, B, N, 16], state [T+1, B, S], reward [T, B], terminated [T, B]) of one episode."""
    env.reset(seed=seed)
    obs, state, reward, terminated = [env.get_obs()], [env.get_state()], [], []
    for a in actions:
        r, t, _ = env.step(a)
        obs.append(env.get_obs())
        state.append(env.get_state())
        reward.append(r)
        terminated.append(t)
    return tuple(map(np.array, (obs, state, reward, terminated)))


@pytest.mark.parametrize("env_args", OPTION_SETS, ids=lambda a: "-".join(map(str, a.values())))
def test_seeded_episodes_repeat_exactly_under_every_option(env_args):
    """The seed alone fixes an episode: fresh envs, an env that played another episode first (what
    a resumed run meets: it builds fresh envs where the straight run reuses its own), and env b
    of another batch size all repeat it bit for bit."""
    n = 4 if env_args.get("learners") == "all_agents" else 3
    steps = env_args.get("max_cycles", T)
    actions = np.random.default_rng(0).integers(0, 5, size=(steps, 3, n))
    first = states_of(MPEFacmacTagEnv(batch_size=3, **env_args), 5, actions)
    reused = MPEFacmacTagEnv(batch_size=3, **env_args)
    states_of(reused, 6, actions)
    for again in (states_of(MPEFacmacTagEnv(batch_size=3, **env_args), 5, actions), states_of(reused, 5, actions)):
        for a, b in zip(first, again):
            np.testing.assert_array_equal(a, b)
    single = states_of(MPEFacmacTagEnv(batch_size=1, **env_args), 5, actions[:, :1])
    for a, b in zip(first, single):
        np.testing.assert_array_equal(a[:, :1], b)
    assert first[3][-1].all() and not first[3][-2].any()  # ends at its last step, not before
    obs = first[0]
    assert not np.array_equal(obs[:, 0], obs[:, 1])
    other = states_of(MPEFacmacTagEnv(batch_size=3, **env_args), 6, actions)[0]
    assert not np.array_equal(obs[0], other[0])


def test_the_prey_draws_from_the_generator_that_pettingzoo_reset_seeds():
    env = MPEFacmacTagEnv(batch_size=1)
    for seed in (3, 4):
        env.reset(seed=seed)
        raw = env.envs[0].unwrapped
        assert raw.scenario.rng is raw.np_random


@pytest.mark.parametrize("max_cycles", [3, 25, 26])
def test_episodes_end_by_truncation_after_max_cycles(max_cycles):
    # 26 is JaxMARL's episode: done is raised when the pre-step counter reaches max_steps = 25.
    env = MPEFacmacTagEnv(batch_size=2, max_cycles=max_cycles)
    env.reset(seed=1)
    assert env.get_env_info()["episode_limit"] == max_cycles
    for t in range(max_cycles):
        _, terminated, info = env.step(np.ones((2, 3), dtype=np.int64))
        last = t == max_cycles - 1
        assert terminated.tolist() == [last] * 2 and info["truncated"].tolist() == [last] * 2


def test_config_builds_through_the_registry():
    config = yaml.safe_load(CONFIG.read_text())
    assert config["env"] == "mpe_facmac_tag"
    params = inspect.signature(MPEFacmacTagEnv.__init__).parameters
    keys = set(params) - {"self", "batch_size", "unknown"}
    assert set(config["env_args"]) <= keys
    # A key the config leaves out takes the default that the archived runs were made with.
    omitted = keys - set(config["env_args"])
    assert omitted <= {"team_reward", "learners"} and all(params[k].default == "predators" for k in omitted)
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
    for bad in ("prey", "Predators", 3, None, ["predators"]):
        with pytest.raises(ValueError, match=r"team_reward must be one of \['predators', 'all_agents', "
                                             rf"'one_predator'\], got {re.escape(repr(bad))}"):
            MPEFacmacTagEnv(batch_size=1, team_reward=bad)
        with pytest.raises(ValueError, match=rf"learners must be one of \['predators', 'all_agents'\], "
                                             rf"got {re.escape(repr(bad))}"):
            MPEFacmacTagEnv(batch_size=1, learners=bad)
    with pytest.raises(TypeError, match=r"valid keys are \['variant', 'view_radius', 'max_cycles', 'team_reward', "
                                        r"'learners'\]"):
        MPEFacmacTagEnv(batch_size=1, team_rewards="all_agents")
    # An infinite radius is full observability: nothing is hidden at the start.
    env = MPEFacmacTagEnv(batch_size=4, view_radius=float("inf"))
    env.reset(seed=2)
    assert np.all(env.get_obs()[:, :, 4:14] != 0.0)


# JaxMARL 0.2.0's SimpleFacmacMPE3a and oxwhirl/facmac's own env under the chaser below, 2000
# 25-step episodes each: mean and standard error per statistic, from
# benchmarks/compare_facmac_tag.py, seed 0 (docs/envs.md has the runs). Team return: the three
# predators' sum on both.
CHASER = {
    "jaxmarl": {
        "capture rate": (0.985, 0.0027),
        "team return": (201.1, 1.9),
        "prey speed": (0.2891, 0.0026),
        "landmarks hidden": (0.4808, 0.0067),
        "prey hidden": (0.2988, 0.0049),
    },
    "facmac": {
        "capture rate": (0.93, 0.0057),
        "team return": (265.6, 3.6),
        "prey speed": (0.4665, 0.0019),
        "landmarks hidden": (0.08972, 0.0035),
        "prey hidden": (0.06842, 0.0025),
    },
}


def chaser_actions(worlds) -> np.ndarray:
    """[B, 3]: each predator of each world moves along the larger axis of its offset to the prey
    (true positions)."""
    pos = np.array([[a.state.p_pos for a in w.agents] for w in worlds])
    offsets = pos[:, N_PREDATORS:N_PREDATORS + 1] - pos[:, :N_PREDATORS]
    along_x = np.abs(offsets[..., 0]) >= np.abs(offsets[..., 1])
    return np.where(along_x, np.where(offsets[..., 0] > 0, 2, 1), np.where(offsets[..., 1] > 0, 4, 3))


@pytest.mark.parametrize("variant", ["jaxmarl", "facmac"])
def test_chaser_statistics_match_the_source(variant):
    """200 episodes of each variant against its source's vendored numbers, within 4 combined SE
    (each variant fails the other's numbers: its team return and prey speed are many SE off)."""
    reference = CHASER[variant]
    env = MPEFacmacTagEnv(batch_size=50, variant=variant)
    worlds = [e.unwrapped.world for e in env.envs]
    per_episode = {name: [] for name in reference}
    for batch in range(4):
        env.reset(seed=100 + batch)
        obs, ret, captured, speed = [env.get_obs()], 0.0, False, 0.0
        for _ in range(T):
            reward = env.step(chaser_actions(worlds))[0]
            ret, captured = ret + reward, captured | (reward > 0)
            speed = speed + np.array([np.linalg.norm(w.agents[N_PREDATORS].state.p_vel) for w in worlds]) / T
            obs.append(env.get_obs())
        obs = np.stack(obs, axis=1)
        per_episode["capture rate"] += list(captured)
        per_episode["team return"] += list(ret)
        per_episode["prey speed"] += list(speed)
        per_episode["landmarks hidden"] += list(np.all(obs[..., 4:8] == 0, axis=-1).mean(axis=(1, 2)))
        per_episode["prey hidden"] += list(np.all(obs[..., 12:14] == 0, axis=-1).mean(axis=(1, 2)))
    for name, (theirs, their_se) in reference.items():
        x = np.array(per_episode[name], dtype=np.float64)
        se = np.hypot(x.std(ddof=1) / np.sqrt(len(x)), their_se)
        assert abs(x.mean() - theirs) < 4 * se, (
            f"{name}: ours {x.mean():.4g} vs {variant} {theirs} (4 SE = {4 * se:.3g})")
