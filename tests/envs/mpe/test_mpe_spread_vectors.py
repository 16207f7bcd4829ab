"""mpe_spread (mpe2's simple_spread_v3) against JaxMARL 0.2.0's SimpleSpreadMPE, from vectors of
JaxMARL's own code (tests/envs/mpe/data/mpe_spread_jaxmarl.json, benchmarks/generate_mpe_vectors.py).

Each episode is replayed from JaxMARL's start with its moves: observations (layout), per-agent
rewards (collisions, local ratio, landmark distances), the team reward (CTRolloutManager's sum)
and the end flags. JaxMARL's episodes last 26 steps, which is ``max_cycles=26``; the default 25
stops one step early. References are float64; the tolerances are float32's.
"""
from __future__ import annotations

import numpy as np
import pytest

from envs.mpe import MPESpreadEnv
from mpe_vectors import OBS_TOL, REWARD_TOL, field, load, place_at_rest, step_and_record

DATA = load("mpe_spread_jaxmarl.json")


def replay(episode: dict, **env_args) -> dict[str, np.ndarray]:
    """obs [T, 3, 18], team reward [T], terminated / truncated [T] and the per-agent rewards
    [steps the episode ran, 3]."""
    env = MPESpreadEnv(batch_size=1, **env_args)
    env.reset(seed=0)
    raw = env.envs[0].unwrapped
    place_at_rest(raw.world, episode["start_pos"])
    # Each agent's own reward, as PettingZoo's parallel step returns it to the batched env.
    inner, per_agent = env.envs[0].step, []

    def step_keeping_rewards(actions):
        result = inner(actions)
        per_agent.append([result[1][name] for name in env.agent_names])
        return result

    env.envs[0].step = step_keeping_rewards
    out = {"obs": [], "rewards": per_agent, "reward": [], "terminated": [], "truncated": []}
    for step in episode["steps"]:
        step_and_record(env, step["actions"], out)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("e", range(len(DATA["episodes"])))
def test_spread_reproduces_jaxmarl(e):
    episode = DATA["episodes"][e]
    assert DATA["meta"]["local_ratio"] == 0.5 and DATA["meta"]["training_agents"] == ["agent_0", "agent_1", "agent_2"]
    ours = replay(episode, max_cycles=26)
    np.testing.assert_allclose(ours["obs"], field(episode, "obs"), **OBS_TOL)
    np.testing.assert_allclose(ours["rewards"], field(episode, "rewards"), **REWARD_TOL)
    np.testing.assert_allclose(ours["reward"], field(episode, "team_reward"), **REWARD_TOL)
    np.testing.assert_allclose(field(episode, "team_reward"), field(episode, "rewards").sum(axis=1), rtol=1e-12)
    done = [step["done"] for step in episode["steps"]]
    assert done == [False] * 25 + [True]
    np.testing.assert_array_equal(ours["terminated"], done)
    np.testing.assert_array_equal(ours["truncated"], done)


def test_the_vectors_pin_collisions_and_the_local_ratio():
    """Agents' rewards differ only by their collision terms: some steps have collisions, so a
    wrong local ratio or a self-collision count would not reproduce them."""
    rewards = np.concatenate([field(episode, "rewards") for episode in DATA["episodes"]])
    # r_i = 0.5 * (-collisions_i) + 0.5 * g: the spread over agents is half a collision count.
    spread = rewards - rewards.max(axis=1, keepdims=True)
    np.testing.assert_allclose(spread * 2, np.round(spread * 2), atol=1e-12)
    assert (spread != 0).any()
    episode = DATA["episodes"][1]  # starts crowded
    for local_ratio in (0.0, 1.0):
        ours = replay(episode, max_cycles=26, local_ratio=local_ratio)
        assert not np.allclose(ours["rewards"], field(episode, "rewards"), **REWARD_TOL)


def test_the_default_25_steps_end_one_step_before_jaxmarl():
    episode = DATA["episodes"][0]
    ours = replay(episode)  # max_cycles 25, the figure-3 config
    assert ours["terminated"][24] and ours["truncated"][24] and not episode["steps"][24]["done"]
    # Up to there the two agree.
    np.testing.assert_allclose(ours["obs"][:25], field(episode, "obs")[:25], **OBS_TOL)
