"""SMAXEnv: the batched training interface, its info flags, reward scale and configs."""
from __future__ import annotations

import numpy as np
import pytest

from envs import REGISTRY
from envs.smax import SCENARIOS
from envs.smax.heuristic_enemy import HeuristicPolicy
from envs.smax.smax_env import SMAXEnv
from utils.config import build_config

STOP = 4


def stop_actions(env: SMAXEnv) -> np.ndarray:
    return np.full((env.batch_size, env.n_agents), STOP)


def random_actions(env: SMAXEnv, rng: np.random.Generator) -> np.ndarray:
    return (rng.random((env.batch_size, env.n_agents, env.n_actions)) * env.get_avail_actions()).argmax(-1)


def test_interface_shapes_and_dtypes():
    env = REGISTRY["smax"](batch_size=4, map_name="3m")
    env.reset(0)
    info = env.get_env_info()
    assert {k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape", "episode_limit")} == {
        "n_agents": 3, "n_actions": 8, "obs_shape": 75, "state_shape": 72, "episode_limit": 101}
    assert info["action_names"] == ["north", "east", "south", "west", "stop", "attack-0", "attack-1", "attack-2"]
    assert info["unit_type_names"] == ["marine", "marauder", "stalker", "zealot", "zergling", "hydralisk"]
    assert info["agent_unit_types"] == ["marine"] * 3
    obs, state, avail = env.get_obs(), env.get_state(), env.get_avail_actions()
    assert obs.shape == (4, 3, 75) and obs.dtype == np.float32
    assert state.shape == (4, 72) and state.dtype == np.float32
    assert avail.shape == (4, 3, 8) and avail.dtype == np.uint8
    np.testing.assert_array_equal(avail[:, :, :5], 1)
    np.testing.assert_array_equal(avail[:, :, 5:], 0)
    reward, terminated, info = env.step(stop_actions(env))
    assert reward.shape == (4,) and reward.dtype == np.float32
    assert terminated.shape == (4,) and terminated.dtype == bool
    assert set(info) == {"won", "truncated"}
    assert all(isinstance(v, np.ndarray) and v.shape == (4,) and v.dtype == bool for v in info.values())


def test_env_info_of_an_asymmetric_map():
    info = SMAXEnv(batch_size=1, map_name="3s5z_vs_3s6z").get_env_info()
    assert (info["n_agents"], info["n_actions"], info["obs_shape"], info["state_shape"]) == (8, 14, 218, 204)
    assert info["agent_unit_types"] == ["stalker"] * 3 + ["zealot"] * 5
    assert SMAXEnv(batch_size=1, map_name="smacv2_5_units").get_env_info()["agent_unit_types"] == ["random"] * 5


def test_reward_is_the_scaled_ally_reward():
    rewards = {}
    for scale in (1.0, 10.0):
        env = SMAXEnv(batch_size=16, reward_scale=scale)
        env.reset(5)
        rng = np.random.default_rng(0)
        total = np.zeros(16)
        for _ in range(101):
            r, terminated, _ = env.step(random_actions(env, rng))
            total += r
            if terminated.all():
                break
        rewards[scale] = total
    assert rewards[1.0].max() > 0
    np.testing.assert_allclose(rewards[10.0], 10 * rewards[1.0], rtol=1e-5)


def run_heuristic_allies(env: SMAXEnv, seed: int):
    allies = HeuristicPolicy(env.world, team=0)
    ps = allies.initial_state(env.batch_size)
    env.reset(seed)
    rng = np.random.default_rng(seed)
    last_reward = np.zeros(env.batch_size)
    lengths = np.zeros(env.batch_size, dtype=int)
    ended = np.zeros(env.batch_size, dtype=bool)
    while not ended.all():
        actions, ps = allies(env.get_obs(), ps, rng)
        avail = env.get_avail_actions()
        actions = np.where(np.take_along_axis(avail, actions[..., None], -1)[..., 0] == 1, actions, STOP)
        reward, terminated, info = env.step(actions)
        last_reward = np.where(ended, last_reward, reward)
        lengths += ~ended
        ended |= terminated
    return last_reward, lengths, info


def test_won_is_the_terminal_reward_of_at_least_one():
    env = SMAXEnv(batch_size=64, reward_scale=1.0)
    last_reward, _, info = run_heuristic_allies(env, seed=3)
    np.testing.assert_array_equal(info["won"], last_reward >= 1.0)
    assert 0 < info["won"].sum() < 64
    snapshot = env.get_state_snapshot()
    enemies_dead = ~snapshot.unit_alive[:, 3:].any(axis=1)
    allies_alive = snapshot.unit_alive[:, :3].any(axis=1)
    np.testing.assert_array_equal(info["won"], enemies_dead & allies_alive)
    assert not info["truncated"].any()


def test_time_limit_truncates():
    env = SMAXEnv(batch_size=3, max_steps=5)
    env.reset(0)
    assert env.episode_limit == 6
    for t in range(1, 7):
        _, terminated, info = env.step(stop_actions(env))
        assert terminated.all() == (t == 6)
    assert info["truncated"].all() and not info["won"].any()


def test_ended_episodes_stay_ended():
    env = SMAXEnv(batch_size=8, max_steps=3)
    env.reset(1)
    for _ in range(4):
        env.step(stop_actions(env))
    snapshot = env.get_state_snapshot()
    bogus = np.full((8, 3), 99)  # ignored and not validated once ended
    reward, terminated, info = env.step(bogus)
    assert terminated.all() and info["truncated"].all() and not reward.any()
    np.testing.assert_array_equal(env.get_state_snapshot().unit_positions, snapshot.unit_positions)
    np.testing.assert_array_equal(env.get_state_snapshot().step, snapshot.step)


def test_ended_envs_are_masked_while_others_run():
    env = SMAXEnv(batch_size=32)
    last_reward, lengths, info = run_heuristic_allies(env, seed=11)
    assert lengths.min() < lengths.max()  # episodes of different lengths in one batch
    np.testing.assert_array_equal(env.get_state_snapshot().step, lengths)


def test_invalid_actions_name_env_agent_and_action():
    env = SMAXEnv(batch_size=2)
    env.reset(0)
    actions = stop_actions(env)
    actions[1, 2] = 5  # attack an enemy out of range
    with pytest.raises(ValueError, match=r"env 1, agent 2: action 5 is not available \(available: \[0, 1, 2, 3, 4\]\)"):
        env.step(actions)
    actions[1, 2] = 8
    with pytest.raises(ValueError, match="env 1, agent 2: action 8 is out of range"):
        env.step(actions)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.full((2, 4), STOP))
    with pytest.raises(ValueError, match="integers"):
        env.step(np.full((2, 3), 4.5))


def test_dead_agents_may_only_stop_and_see_zeros():
    env = SMAXEnv(batch_size=64)
    run_heuristic_allies(env, seed=2)
    dead = ~env.get_state_snapshot().unit_alive[:, :3]
    assert dead.any()
    avail = env.get_avail_actions()
    np.testing.assert_array_equal(avail[dead], np.eye(8, dtype=np.uint8)[[STOP] * int(dead.sum())])
    assert not env.get_obs()[dead].any()


@pytest.mark.parametrize("bad", ["0.1.0", "0.0.3", 0.2, None, "v0.0.2"])
def test_a_bad_jaxmarl_version_names_the_key_and_the_choices(bad):
    with pytest.raises(ValueError, match=rf"jaxmarl_version must be one of \['0.2.0', '0.0.2'\], got {bad!r}"):
        SMAXEnv(batch_size=1, jaxmarl_version=bad)
    with pytest.raises(ValueError, match="jaxmarl_version must be one of"):
        REGISTRY["smax"](batch_size=1, map_name="3m", jaxmarl_version=bad)


def test_jaxmarl_002_env_info():
    env = SMAXEnv(batch_size=2, map_name="3m", jaxmarl_version="0.0.2")
    info = env.get_env_info()
    assert (info["obs_shape"], info["state_shape"], info["n_actions"]) == (65, 72, 8)
    assert "obs_bound" not in info  # raw last actions and cooldowns: no bound for uint8 storage
    assert env.get_obs().shape == (2, 3, 65)
    assert "obs_bound" in SMAXEnv(batch_size=1).get_env_info()


def test_unknown_env_arg_names_the_key_and_valid_keys():
    with pytest.raises(TypeError, match=r"unknown env_args \['num_agents_per_team'\].*map_name.*max_steps"):
        SMAXEnv(batch_size=1, num_agents_per_team=3)
    with pytest.raises(ValueError, match="unknown SMAX map"):
        SMAXEnv(batch_size=1, map_name="corridor")


@pytest.mark.parametrize("version", ["0.2.0", "0.0.2"])
def test_seeded_episodes_reproduce_and_do_not_depend_on_the_batch(version):
    big = SMAXEnv(batch_size=6, jaxmarl_version=version)
    small = SMAXEnv(batch_size=2, jaxmarl_version=version)
    big.reset(9)
    small.reset(9)
    for _ in range(10):
        big.step(stop_actions(big))
        small.step(stop_actions(small))
    np.testing.assert_allclose(big.get_state()[:2], small.get_state(), atol=1e-6)
    again = SMAXEnv(batch_size=6, jaxmarl_version=version)
    again.reset(9)
    for _ in range(10):
        again.step(stop_actions(again))
    np.testing.assert_array_equal(big.get_state(), again.get_state())
    again.reset(10)
    assert not np.array_equal(again.get_state(), SMAXEnv(batch_size=6, jaxmarl_version=version).get_state())


@pytest.mark.parametrize("map_name", ["3m", "2s3z"])
def test_jaxmarl_002_episodes_are_bit_for_bit_reproducible(map_name):
    """Whole heuristic-ally episodes, deaths and dead enemies walking included: the same seed
    gives the same bits of every obs, state, avail mask and reward."""
    def play() -> tuple[list[np.ndarray], SMAXEnv]:
        env = SMAXEnv(batch_size=8, map_name=map_name, jaxmarl_version="0.0.2")
        allies = HeuristicPolicy(env.world, team=0)
        ps = allies.initial_state(8)
        env.reset(4)
        rng = np.random.default_rng(0)
        out, ended = [], np.zeros(8, dtype=bool)
        while not ended.all():
            out += [env.get_obs(), env.get_state(), env.get_avail_actions()]
            actions, ps = allies(env.get_obs(), ps, rng)
            avail = env.get_avail_actions()
            actions = np.where(np.take_along_axis(avail, actions[..., None], -1)[..., 0] == 1, actions, STOP)
            reward, terminated, _ = env.step(actions)
            out.append(reward)
            ended |= terminated
        return out, env

    first, env = play()
    second, _ = play()
    assert len(first) == len(second) and all(np.array_equal(a, b) for a, b in zip(first, second))
    assert not env.get_state_snapshot().unit_alive.all()


def test_render_returns_an_rgb_frame():
    env = SMAXEnv(batch_size=2)
    env.reset(0)
    frame = env.render(1)
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0


@pytest.mark.parametrize("map_name", sorted(SCENARIOS))
def test_every_map_has_an_env_config_that_builds(map_name):
    config = build_config("qmix", f"smax_{map_name}", [])
    assert config["env"] == "smax" and config["env_args"]["map_name"] == map_name
    env = REGISTRY["smax"](batch_size=2, **config["env_args"])
    assert env.world.map_name == map_name


@pytest.mark.parametrize("map_name", ["3m", "2s3z", "6h_vs_8z", "smacv2_10_units"])
def test_observations_stay_within_the_declared_bound(map_name):
    """uint8 replay storage relies on obs_bound: |obs| <= bound, up to the half code step that
    Quantized8Codec saturates (SMACv2 spawns can start a unit just outside the map)."""
    env = SMAXEnv(batch_size=16, map_name=map_name)
    bound = env.get_env_info()["obs_bound"]
    rng = np.random.default_rng(0)
    largest = 0.0
    for episode in range(2):
        env.reset(episode)
        for _ in range(env.episode_limit):
            largest = max(largest, float(np.abs(env.get_obs()).max()))
            _, done, _ = env.step(random_actions(env, rng))
            if done.all():
                break
    assert 0.99 <= largest <= bound * (1 + 1 / 254)


@pytest.mark.parametrize("bad", [2.7, "3", True, 0, None])
def test_bad_batch_size_types_are_rejected_naming_the_value(bad):
    with pytest.raises(ValueError, match=f"batch_size must be an int >= 1, got {bad!r}"):
        SMAXEnv(batch_size=bad)


@pytest.mark.parametrize("bad", [2.7, "3", True, -1])
def test_bad_seed_types_are_rejected_naming_the_value(bad):
    env = SMAXEnv(batch_size=1)
    with pytest.raises(ValueError, match=f"seed must be a non-negative int or None, got {bad!r}"):
        env.reset(bad)
    env.reset(np.int64(3))  # numpy integers are ints


@pytest.mark.parametrize(("value", "shown"), [(np.uint64(2**64 - 1), "18446744073709551615"), (np.inf, "inf"),
                                              (-np.inf, "-inf"), (9.0, "9.0")])
def test_bad_action_values_are_reported_as_given(value, shown):
    env = SMAXEnv(batch_size=2)
    env.reset(0)
    actions = np.full((2, 3), STOP, dtype=np.asarray(value).dtype)
    actions[1, 2] = value
    with pytest.raises(ValueError, match=rf"env 1, agent 2: action {shown} is out of range \[0, 8\)"):
        env.step(actions)


@pytest.mark.parametrize("version", ["0.2.0", "0.0.2"])
def test_env_step_equals_the_world_and_heuristic_stepped_apart(version):
    # SMAXEnv draws the heuristic's and the world's uniforms in one block: the same values
    from envs.smax.streams import EnvStreams

    env = SMAXEnv(batch_size=4, map_name="3m", jaxmarl_version=version)
    env.reset(5)
    world, policy = env.world, HeuristicPolicy(env.world, team=1)
    streams = EnvStreams.from_seed(5, 4)
    state = world.reset(streams, 4)
    policy_state = policy.initial_state(4)
    rng = np.random.default_rng(0)
    while not state.done.all():
        allies = random_actions(env, rng)
        env.step(allies)
        enemies, policy_state = policy(world.get_obs(state, team=1), policy_state, streams)
        allies = np.where(state.done[:, None], STOP, allies)
        state, _, _ = world.step(state, np.concatenate([allies, enemies], axis=1), streams)
        snapshot = env.get_state_snapshot()
        for name in ("unit_positions", "unit_health", "unit_weapon_cooldowns", "unit_alive", "prev_actions", "done"):
            np.testing.assert_array_equal(getattr(snapshot, name), getattr(state, name), err_msg=name)
        np.testing.assert_array_equal(env.get_obs(), world.get_obs(state, team=0))
