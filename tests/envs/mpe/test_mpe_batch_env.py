"""MPESpreadEnv / MPETagEnv against raw PettingZoo mpe2, plus the batched-interface semantics."""
from __future__ import annotations

import inspect
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import yaml
from mpe2 import simple_spread_v3, simple_tag_v3
from pettingzoo import ParallelEnv

from envs import REGISTRY
from envs.mpe import MPESpreadEnv, MPETagEnv
from envs.mpe.batch_env import ACTION_NAMES, env_seeds
from envs.mpe.flee_prey import flee_actions

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config" / "envs"
T = 25


def raw_spread() -> ParallelEnv:
    return simple_spread_v3.parallel_env(N=3, local_ratio=0.5, max_cycles=T, continuous_actions=False)


def raw_tag() -> ParallelEnv:
    return simple_tag_v3.parallel_env(
        num_good=1, num_adversaries=3, num_obstacles=2, max_cycles=T, continuous_actions=False
    )


def raw_prey_action(env: MPETagEnv, raw_obs: dict[str, np.ndarray]) -> int:
    """The flee move computed independently from one raw env's predator observations."""
    obs = np.stack([raw_obs[f"adversary_{i}"] for i in range(3)])[None].astype(np.float64)
    col = 4 + 2 * 2 + 2 * 2  # own vel+pos, 2 obstacles, 2 other predators -> the prey's offset
    return int(flee_actions(obs[:, :, col : col + 2], obs[:, 0, -2:], obs[:, :, 0:2], env.prey_physics)[0])


def assert_matches_raw(
    env: MPESpreadEnv | MPETagEnv, make_raw: Callable[[], ParallelEnv], seed: int, steps: int, prey: bool
) -> None:
    """Step the wrapper and B raw envs (seeded as documented) with the same actions; compare."""
    B = env.batch_size
    raws = [make_raw() for _ in range(B)]
    raw_obs = [raw.reset(seed=s)[0] for raw, s in zip(raws, env_seeds(seed, B))]
    env.reset(seed=seed)
    names = env.agent_names
    rng = np.random.default_rng(seed)
    for t in range(steps):
        np.testing.assert_array_equal(env.get_obs(), [[o[n] for n in names] for o in raw_obs])
        np.testing.assert_array_equal(env.get_state(), [raw.state() for raw in raws])
        actions = rng.integers(0, 5, size=(B, 3))
        reward, terminated, info = env.step(actions)
        expected = np.zeros(B, dtype=np.float32)
        for b, raw in enumerate(raws):
            act = dict(zip(names, actions[b].tolist()))
            if prey:
                act["agent_0"] = raw_prey_action(env, raw_obs[b])
            raw_obs[b], rew, term, trunc, _ = raw.step(act)
            expected[b] = sum(rew[n] for n in names)
            assert not any(term.values())
            assert all(trunc.values()) == (t == T - 1)
        np.testing.assert_array_equal(reward, expected)
        np.testing.assert_array_equal(terminated, np.full(B, t == T - 1))
        np.testing.assert_array_equal(info["truncated"], np.full(B, t == T - 1))
        assert set(info) == {"truncated"}
    np.testing.assert_array_equal(env.get_obs(), [[o[n] for n in names] for o in raw_obs])


def test_spread_full_episode_matches_raw_pettingzoo():
    assert_matches_raw(MPESpreadEnv(batch_size=3), raw_spread, seed=7, steps=T, prey=False)


def test_tag_full_episode_matches_raw_pettingzoo_with_the_prey_policy():
    assert_matches_raw(MPETagEnv(batch_size=3), raw_tag, seed=11, steps=T, prey=True)


def test_env_info_shapes_and_dtypes():
    spread, tag = MPESpreadEnv(batch_size=2), MPETagEnv(batch_size=2)
    assert spread.get_env_info() == {
        "n_agents": 3,
        "n_actions": 5,
        "obs_shape": 18,
        "state_shape": 54,
        "episode_limit": 25,
        "action_names": ["no-op", "left", "right", "down", "up"],
        "agent_names": ["agent_0", "agent_1", "agent_2"],
    }
    info = tag.get_env_info()
    sizes = [info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape", "episode_limit")]
    assert sizes == [3, 5, 16, 62, 25]
    assert info["agent_names"] == ["adversary_0", "adversary_1", "adversary_2"]
    for env, obs_dim, state_dim in ((spread, 18, 54), (tag, 16, 62)):
        env.reset(seed=0)
        obs, state, avail = env.get_obs(), env.get_state(), env.get_avail_actions()
        assert obs.shape == (2, 3, obs_dim) and obs.dtype == np.float32
        assert state.shape == (2, state_dim) and state.dtype == np.float32
        assert avail.dtype == np.uint8 and np.array_equal(avail, np.ones((2, 3, 5)))
        reward, terminated, info = env.step(np.zeros((2, 3), dtype=np.int64))
        assert reward.dtype == np.float32 and reward.shape == (2,)
        assert terminated.dtype == bool and info["truncated"].dtype == bool


def test_state_is_the_concatenation_of_observations():
    spread = MPESpreadEnv(batch_size=2)
    spread.reset(seed=1)
    spread.step(np.ones((2, 3), dtype=np.int64))
    np.testing.assert_array_equal(spread.get_state(), spread.get_obs().reshape(2, -1))
    tag = MPETagEnv(batch_size=2)
    tag.reset(seed=1)
    state = tag.get_state()
    np.testing.assert_array_equal(state[:, :48], tag.get_obs().reshape(2, -1))
    # The prey's own obs closes the state: its velocity and position come first.
    prey_pos = [tag.envs[b].unwrapped.world.agents[3].state.p_pos for b in range(2)]
    np.testing.assert_allclose(state[:, 50:52], prey_pos, rtol=1e-6)


def test_action_names_follow_mpe2_force_directions():
    env = MPESpreadEnv(batch_size=1)
    env.reset(seed=3)
    world = env.envs[0].unwrapped.world
    for i, agent in enumerate(world.agents):
        agent.state.p_pos = np.array([3.0 * i, 0.0])  # far apart: no contact force
    # The first step moves nothing (position uses the old velocity); it sets v = 5 * dir * dt.
    env.step(np.array([[1, 2, 3]]))
    np.testing.assert_allclose([a.state.p_vel for a in world.agents], [[-0.5, 0], [0.5, 0], [0, -0.5]])
    env.step(np.array([[4, 0, 0]]))
    np.testing.assert_allclose(world.agents[0].state.p_vel, [-0.375, 0.5])
    assert ACTION_NAMES == ["no-op", "left", "right", "down", "up"]


def test_tag_predator_observation_layout():
    env = MPETagEnv(batch_size=1)
    env.reset(seed=6)
    env.step(np.array([[1, 2, 4]]))
    world = env.envs[0].unwrapped.world
    prey = world.agents[3].state
    for i, obs in enumerate(env.get_obs()[0]):
        me = world.agents[i].state
        np.testing.assert_allclose(obs[0:4], np.r_[me.p_vel, me.p_pos], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(obs[12:14], prey.p_pos - me.p_pos, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(obs[14:16], prey.p_vel, rtol=1e-6, atol=1e-7)


def test_tag_team_reward_sums_the_three_predators_capture_rewards():
    env = MPETagEnv(batch_size=2)
    env.reset(seed=5)
    for b, offsets in enumerate(([0.01, 0.0], [2.0, 2.0])):
        world = env.envs[b].unwrapped.world
        for i, entity in enumerate(world.entities):
            entity.state.p_pos = np.array([3.0 * i, 10.0])
            entity.state.p_vel = np.zeros(2)
        world.agents[0].state.p_pos = world.agents[3].state.p_pos + np.array(offsets)
    # Env 0: predator 0 touches the prey, so each of the 3 predators gets +10. Env 1: nobody.
    reward, _, _ = env.step(np.zeros((2, 3), dtype=np.int64))
    np.testing.assert_array_equal(reward, [30.0, 0.0])


def test_ended_episodes_stay_ended_until_reset():
    env = MPESpreadEnv(batch_size=2)
    env.reset(seed=2)
    env.envs[0].unwrapped.scenario.is_terminal = lambda world: True
    reward, terminated, info = env.step(np.zeros((2, 3), dtype=np.int64))
    assert reward[0] != 0.0
    np.testing.assert_array_equal(terminated, [True, False])
    np.testing.assert_array_equal(info["truncated"], [False, False])
    frozen = env.get_obs()[0]
    for t in range(1, T):
        # Env 0's actions are garbage; they must be ignored, not validated.
        actions = np.array([[99, -1, 7], [0, 1, 2]])
        reward, terminated, info = env.step(actions)
        assert reward[0] == 0.0 and reward[1] != 0.0
        np.testing.assert_array_equal(terminated, [True, t == T - 1])
        np.testing.assert_array_equal(info["truncated"], [False, t == T - 1])
        np.testing.assert_array_equal(env.get_obs()[0], frozen)
    assert env.envs[0].unwrapped.steps == 1 and env.envs[1].unwrapped.steps == T
    reward, terminated, _ = env.step(np.full((2, 3), 4.5))
    np.testing.assert_array_equal(reward, [0.0, 0.0])
    np.testing.assert_array_equal(terminated, [True, True])
    env.reset(seed=2)
    _, terminated, info = env.step(np.zeros((2, 3), dtype=np.int64))
    np.testing.assert_array_equal(terminated, [True, False])


@pytest.mark.parametrize(
    ("actions", "match"),
    [
        (np.array([[0, 0, 0], [0, 0, 5]]), r"env 1, agent 2: action 5 is out of range"),
        (np.array([[0, -1, 0], [0, 0, 0]]), r"env 0, agent 1: action -1 is out of range"),
        (np.zeros((2, 2), dtype=np.int64), r"shape \(2, 3\)"),
        (np.zeros(6, dtype=np.int64), r"shape \(2, 3\)"),
        (np.full((2, 3), 1.5), r"must be integers"),
        (np.full((2, 3), "up"), r"must be integers"),
    ],
)
def test_invalid_actions_raise_value_errors(actions, match):
    env = MPETagEnv(batch_size=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(actions)


def test_integral_float_actions_act_like_ints():
    a, b = MPESpreadEnv(batch_size=2), MPESpreadEnv(batch_size=2)
    a.reset(seed=4)
    b.reset(seed=4)
    actions = np.array([[0, 1, 2], [3, 4, 0]])
    np.testing.assert_array_equal(a.step(actions)[0], b.step(actions.astype(np.float32))[0])
    np.testing.assert_array_equal(a.get_obs(), b.get_obs())


def test_unknown_and_bad_env_args_are_rejected():
    valid = r"valid keys are \['n_agents', 'local_ratio', 'max_cycles'\]"
    with pytest.raises(TypeError, match=r"unknown env_args \['n_agent'\]; " + valid):
        REGISTRY["mpe_spread"](batch_size=1, n_agent=3)
    with pytest.raises(TypeError, match=r"num_good.*'n_obstacles'"):
        REGISTRY["mpe_tag_flee"](batch_size=1, num_good=2)
    with pytest.raises(ValueError, match="local_ratio"):
        MPESpreadEnv(batch_size=1, local_ratio=1.5)
    with pytest.raises(ValueError, match="batch_size"):
        MPETagEnv(batch_size=0)
    with pytest.raises(ValueError, match="max_cycles"):
        MPETagEnv(batch_size=1, max_cycles=2.5)
    with pytest.raises(ValueError, match="seed"):
        MPESpreadEnv(batch_size=1).reset(seed=-1)


def test_non_finite_observation_names_env_and_agent():
    env = MPESpreadEnv(batch_size=2)
    env.reset(seed=0)
    inner = env.envs[1].step

    def poisoned(actions):
        obs, *rest = inner(actions)
        obs["agent_2"] = np.full_like(obs["agent_2"], np.nan)
        return (obs, *rest)

    env.envs[1].step = poisoned
    with pytest.raises(RuntimeError, match="env 1, agent agent_2: PettingZoo returned a non-finite"):
        env.step(np.zeros((2, 3), dtype=np.int64))


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        MPETagEnv(batch_size=1).step(np.zeros((1, 3), dtype=np.int64))


def test_getters_return_copies():
    env = MPESpreadEnv(batch_size=1)
    env.reset(seed=0)
    obs = env.get_obs()
    obs[:] = 123.0
    env.get_avail_actions()[:] = 0
    assert not np.any(env.get_obs() == 123.0)
    assert env.get_avail_actions().all()


def rollout(env: MPESpreadEnv | MPETagEnv, seed: int, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """obs [T+1, B, N, obs] and rewards [T, B] of one episode under fixed actions [T, B, N]."""
    env.reset(seed=seed)
    obs, rewards = [env.get_obs()], []
    for a in actions:
        rewards.append(env.step(a)[0])
        obs.append(env.get_obs())
    return np.array(obs), np.array(rewards)


@pytest.mark.parametrize("cls", [MPESpreadEnv, MPETagEnv])
def test_seed_reproducibility(cls):
    actions = np.random.default_rng(0).integers(0, 5, size=(T, 2, 3))
    obs_a, rew_a = rollout(cls(batch_size=2), 9, actions)
    obs_b, rew_b = rollout(cls(batch_size=2), 9, actions)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = rollout(cls(batch_size=2), 10, actions)
    assert not np.array_equal(obs_a[0], obs_c[0])
    # The two envs of one batch start differently, and seed=None draws fresh starts.
    assert not np.array_equal(obs_a[0, 0], obs_a[0, 1])
    env = cls(batch_size=1)
    env.reset()
    first = env.get_obs()
    env.reset()
    assert not np.array_equal(first, env.get_obs())


@pytest.mark.parametrize("cls", [MPESpreadEnv, MPETagEnv])
def test_env_b_does_not_depend_on_batch_size(cls):
    actions = np.random.default_rng(1).integers(0, 5, size=(T, 4, 3))
    obs4, rew4 = rollout(cls(batch_size=4), 21, actions)
    obs1, rew1 = rollout(cls(batch_size=1), 21, actions[:, :1])
    obs2, rew2 = rollout(cls(batch_size=2), 21, actions[:, :2])
    np.testing.assert_array_equal(obs4[:, :1], obs1)
    np.testing.assert_array_equal(rew4[:, :1], rew1)
    np.testing.assert_array_equal(obs4[:, :2], obs2)
    np.testing.assert_array_equal(rew4[:, :2], rew2)
    assert env_seeds(21, 4)[:2] == env_seeds(21, 2)


@pytest.mark.parametrize(("name", "cls"), [("mpe_spread", MPESpreadEnv), ("mpe_tag_flee", MPETagEnv)])
def test_configs_build_through_the_registry(name, cls):
    config = yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())
    assert config["env"] == name
    params = set(inspect.signature(cls.__init__).parameters) - {"self", "batch_size", "unknown"}
    assert set(config["env_args"]) == params
    env = REGISTRY[name](batch_size=2, **config["env_args"])
    assert isinstance(env, cls)
    assert env.get_env_info()["episode_limit"] == config["env_args"]["max_cycles"] == 25
    assert (config["t_max"], config["buffer_size"], config["rnn_hidden_dim"]) == (2050000, 5000, 64)


@pytest.mark.parametrize("bad", [2.7, "3", True, 0, None])
def test_bad_batch_size_types_are_rejected_naming_the_value(bad):
    with pytest.raises(ValueError, match=f"batch_size must be an int >= 1, got {bad!r}"):
        MPESpreadEnv(batch_size=bad)


@pytest.mark.parametrize("bad", [2.7, "3", True, -1])
def test_bad_seed_types_are_rejected_naming_the_value(bad):
    with pytest.raises(ValueError, match=f"seed must be a non-negative int or None, got {bad!r}"):
        MPESpreadEnv(batch_size=1).reset(seed=bad)


@pytest.mark.parametrize(("value", "shown"), [(np.uint64(2**64 - 1), "18446744073709551615"), (np.inf, "inf"),
                                              (-np.inf, "-inf"), (9.0, "9.0")])
def test_bad_action_values_are_reported_as_given(value, shown):
    env = MPESpreadEnv(batch_size=2)
    env.reset(seed=0)
    actions = np.zeros((2, 3), dtype=np.asarray(value).dtype)
    actions[1, 2] = value
    with pytest.raises(ValueError, match=rf"env 1, agent 2: action {shown} is out of range \[0, 5\)"):
        env.step(actions)
