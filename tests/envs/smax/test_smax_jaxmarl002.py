"""``jaxmarl_version="0.0.2"`` against the real jaxmarl 0.0.2 (data/smax_jaxmarl002_vectors.json).

The vectors were recorded by benchmarks/smax_jaxmarl002_vectors.py (docs/smax.md, "jaxmarl
0.0.2"): HeuristicEnemySMAX episodes on seven maps with every state's observations (all units),
world state and avail masks, every transition's joint actions, cooldown draws, rewards and done
flag, the enemies' heuristic states and chase draws, and per-map episode statistics. JaxMARL's
states are converted to ``SMAXState``s and our world is stepped from them with JaxMARL's actions
and draws, as test_smax_vectors.py does with the 0.2.0 vectors. Float32 tolerances (positions
1e-4: JaxMARL's movement vectors are rotated diagonals, docs/smax.md D3). Read as 0.2.0 (the
version forced to "0.2.0" throughout) the sizes, observations, one-step and rolled transitions
fail on every map, and the statistics of 3s_vs_5z and 6h_vs_8z; the heuristic's decisions do
not depend on the version. ``test_the_vectors_reject_the_020_rules`` keeps part of that check.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from envs.smax import SMAXState, SMAXWorld
from envs.smax.heuristic_enemy import HeuristicPolicy, HeuristicPolicyState
from envs.smax.smax_env import SMAXEnv
from smax_rollouts import play_out

VECTORS = json.loads((Path(__file__).resolve().parent / "data" / "smax_jaxmarl002_vectors.json").read_text())
MAPS = sorted(VECTORS["maps"])
TOL = dict(rtol=1e-5, atol=1e-5)
POSITION_TOL = dict(rtol=0, atol=1e-4)
ROLLED_TOL = dict(rtol=0, atol=0.1)
STOP = 4


def world_of(map_name: str, version: str = "0.0.2") -> SMAXWorld:
    return SMAXWorld(map_name, jaxmarl_version=version)


def episodes(map_name: str) -> list[dict]:
    return VECTORS["maps"][map_name]["episodes"]


def jax_state(world: SMAXWorld, episode: dict, t: int) -> SMAXState:
    """JaxMARL's state before step t (t = 0: the reset) as a one-env ``SMAXState``.

    0.0.2 keeps one raw last action per unit (``prev_actions``); the 0.2.0 fields are derived from
    it (0.0.2's observations do not read them)."""
    s = episode["states"]
    last = np.asarray(s["prev_actions"][t], dtype=np.int32)
    n = world.num_units
    return SMAXState(
        unit_positions=np.asarray(s["unit_positions"][t], dtype=np.float32).reshape(1, n, 2),
        unit_alive=np.asarray(s["unit_alive"][t], dtype=bool).reshape(1, n),
        unit_teams=world.team.astype(np.float32).reshape(1, n),
        unit_health=np.asarray(s["unit_health"][t], dtype=np.float32).reshape(1, n),
        unit_types=np.asarray(episode["unit_types"], dtype=np.uint8).reshape(1, n),
        unit_weapon_cooldowns=np.asarray(s["unit_weapon_cooldowns"][t], dtype=np.float32).reshape(1, n),
        prev_movement_actions=world._moves[last].reshape(1, n, 2),
        prev_attack_actions=np.where(last >= 5, last, 0).astype(np.int32).reshape(1, n),
        prev_actions=last.reshape(1, n),
        step=np.asarray([s["time"][t]], dtype=np.int32),
        done=np.asarray([s["terminal"][t]], dtype=bool),
    )


def transitions(episode: dict):
    """``t`` of every recorded step (state t -> state t + 1)."""
    return range(len(episode["actions"]))


def step_from(world: SMAXWorld, episode: dict, t: int, state: SMAXState | None = None):
    """Our step t from JaxMARL's state t (or ``state``) with JaxMARL's actions and cooldown draws."""
    state = jax_state(world, episode, t) if state is None else state
    actions = np.asarray([episode["actions"][t]], dtype=np.int64)
    jitter = np.asarray([episode["jitter"][t]], dtype=np.float32)
    return world.advance(state, actions, jitter)


def assert_state_matches(ours: SMAXState, episode: dict, t: int, msg: str, position_tol: dict = POSITION_TOL) -> None:
    s = episode["states"]
    np.testing.assert_allclose(ours.unit_positions[0], s["unit_positions"][t], err_msg=msg, **position_tol)
    np.testing.assert_allclose(ours.unit_health[0], s["unit_health"][t], err_msg=msg, **TOL)
    np.testing.assert_array_equal(ours.unit_alive[0], s["unit_alive"][t], err_msg=msg)
    np.testing.assert_allclose(ours.unit_weapon_cooldowns[0], s["unit_weapon_cooldowns"][t], err_msg=msg, **TOL)
    np.testing.assert_array_equal(ours.prev_actions[0], s["prev_actions"][t], err_msg=msg)
    assert ours.step[0] == s["time"][t] and ours.done[0] == s["terminal"][t], msg


def test_the_vectors_cover_seven_maps_and_dead_units_acting():
    assert VECTORS["jaxmarl"] == "0.0.2"
    assert set(MAPS) >= {"3m", "2s3z", "5m_vs_6m", "3s5z", "3s_vs_5z"}
    for map_name in MAPS:
        acting_dead = 0
        for episode in episodes(map_name):
            alive = np.asarray(episode["states"]["unit_alive"][:-1])
            acts = np.asarray(episode["actions"])
            acting_dead += int((~alive & (acts != STOP)).sum())
        assert acting_dead > 0, f"{map_name}: no step where a dead unit moves"


@pytest.mark.parametrize("map_name", MAPS)
def test_sizes(map_name):
    world = world_of(map_name)
    n = world.num_units
    assert world.obs_dim == 11 * (n - 1) + 10 and world.state_dim == 12 * n
    episode = episodes(map_name)[0]
    assert np.asarray(episode["obs"][0]).shape == (n, world.obs_dim)
    assert len(episode["world_state"][0]) == world.state_dim
    if map_name == "3m":
        assert world.obs_dim == 65


@pytest.mark.parametrize("map_name", MAPS)
def test_observations_world_state_and_avail_masks(map_name):
    world = world_of(map_name)
    na = world.num_allies
    for e, episode in enumerate(episodes(map_name)):
        for k, t in enumerate(episode["obs_steps"]):
            np.testing.assert_allclose(world.get_obs(jax_state(world, episode, t))[0], episode["obs"][k],
                                       err_msg=f"{map_name} episode {e} state {t}", **TOL)
        for t in range(len(episode["world_state"])):
            state = jax_state(world, episode, t)
            msg = f"{map_name} episode {e} state {t}"
            np.testing.assert_allclose(world.get_world_state(state)[0], episode["world_state"][t], err_msg=msg, **TOL)
            allies, enemies = world.get_avail_actions(state)
            np.testing.assert_array_equal(allies[0], episode["avail"][t][:na], err_msg=msg)
            np.testing.assert_array_equal(enemies[0], episode["avail"][t][na:], err_msg=msg)


@pytest.mark.parametrize("map_name", MAPS)
def test_one_step_from_each_jaxmarl_state(map_name):
    world = world_of(map_name)
    for e, episode in enumerate(episodes(map_name)):
        for t in transitions(episode):
            nxt, rewards, done = step_from(world, episode, t)
            msg = f"{map_name} episode {e} step {t}"
            assert_state_matches(nxt, episode, t + 1, msg)
            np.testing.assert_allclose(rewards[0], episode["rewards"][t], err_msg=msg, **TOL)
            assert done[0] == episode["done"][t], msg


@pytest.mark.parametrize("map_name", MAPS)
def test_whole_episodes_rolled_by_our_world(map_name):
    """From JaxMARL's reset state only, our own states along the whole episode: every hit, death,
    cooldown and reward as JaxMARL's. Positions drift apart in crowds (one-step differences of
    ~3e-6, from the movement vectors, D3, and the push's summation order, grow through chains of
    collisions: 0.05 at most over these episodes), hence their looser tolerance here."""
    world = world_of(map_name)
    for e, episode in enumerate(episodes(map_name)):
        state = jax_state(world, episode, 0)
        for t in transitions(episode):
            state, rewards, _ = step_from(world, episode, t, state)
            assert_state_matches(state, episode, t + 1, f"{map_name} episode {e} step {t} (rolled)", ROLLED_TOL)
            np.testing.assert_allclose(rewards[0], episode["rewards"][t], **TOL)
        assert episode["obs_steps"][-1] == len(episode["actions"])
        np.testing.assert_allclose(world.get_obs(state)[0], episode["obs"][-1], rtol=0, atol=0.02)


@pytest.mark.parametrize("map_name", MAPS)
def test_heuristic_enemy_decisions(map_name):
    """Each step's enemy actions and next heuristic state from JaxMARL's state and heuristic
    state, our chase draw set to the slot JaxMARL's drew (the rest is deterministic)."""
    world = world_of(map_name)
    policy = HeuristicPolicy(world, team=1)
    na, ne = world.num_allies, world.num_enemies
    decisions = 0
    for e, episode in enumerate(episodes(map_name)):
        h = episode["heuristic"]
        for t in transitions(episode):
            obs = world.get_obs(jax_state(world, episode, t), team=1)
            policy_state = HeuristicPolicyState(np.asarray([h["default_target"][t]], dtype=np.float32),
                                                np.asarray([h["last_attacked_enemy"][t]], dtype=np.int64))
            uniforms = np.zeros((1, 2, ne, na), dtype=np.float32)
            uniforms[0, 0, np.arange(ne), h["chase_slot"][t]] = 0.5
            actions, nxt = policy.act(obs, policy_state, uniforms)
            msg = f"{map_name} episode {e} step {t}"
            np.testing.assert_array_equal(actions[0], episode["actions"][t][na:], err_msg=msg)
            np.testing.assert_allclose(nxt.default_target[0], h["default_target"][t + 1], err_msg=msg, **TOL)
            np.testing.assert_array_equal(nxt.last_attacked_enemy[0], h["last_attacked_enemy"][t + 1], err_msg=msg)
            decisions += ne
    assert decisions > 0


def rollout_statistics(map_name: str, ally_policy: str, episodes_: int, seed: int) -> dict[str, np.ndarray]:
    """(won, unscaled return, length) of our SMAXEnv, the allies as the generator's."""
    env = SMAXEnv(batch_size=episodes_, map_name=map_name, reward_scale=1.0, jaxmarl_version="0.0.2")
    won, returns, lengths = play_out(env, ally_policy, seed)
    return {"won": won, "return": returns, "length": lengths}


STAT_CASES = [(m, s["ally_policy"]) for m in MAPS for s in VECTORS["maps"][m]["statistics"]]


@pytest.mark.parametrize("map_name,ally_policy", STAT_CASES)
def test_episode_statistics(map_name, ally_policy):
    """Win rate, mean return and mean length within 4 combined standard errors of JaxMARL's
    (our 2048 episodes at a fixed seed, JaxMARL's ``episodes``)."""
    ref = next(s for s in VECTORS["maps"][map_name]["statistics"] if s["ally_policy"] == ally_policy)
    ours = rollout_statistics(map_name, ally_policy, 2048, seed=11)
    n_ref, n_ours = ref["episodes"], len(ours["won"])

    def close(value: float, expected: float, sd_ref: float, sd_ours: float) -> bool:
        return abs(value - expected) <= 4 * math.sqrt(sd_ref**2 / n_ref + sd_ours**2 / n_ours) + 1e-3

    p = ref["win_rate"]
    assert close(ours["won"].mean(), p, math.sqrt(p * (1 - p)), ours["won"].std()), (ours["won"].mean(), p)
    assert close(ours["return"].mean(), ref["return_mean"], ref["return_sd"], ours["return"].std()), (
        ours["return"].mean(), ref["return_mean"])
    assert close(ours["length"].mean(), ref["length_mean"], ref["length_sd"], ours["length"].std()), (
        ours["length"].mean(), ref["length_mean"])


def test_the_vectors_reject_the_020_rules():
    """The same checks on the jaxmarl 0.2.0 reading: the observations do not even have 0.0.2's
    size, and stepped from JaxMARL 0.0.2's states the 0.2.0 world misses on every map (frozen
    dead units that no longer push)."""
    for map_name in MAPS:
        world = world_of(map_name, "0.2.0")
        episode = episodes(map_name)[0]
        assert world.get_obs(jax_state(world, episode, 0)).shape[-1] != np.asarray(episode["obs"][0]).shape[-1]
        missed = 0
        for episode in episodes(map_name):
            for t in transitions(episode):
                nxt, _, _ = step_from(world, episode, t)
                missed += not np.allclose(nxt.unit_positions[0], episode["states"]["unit_positions"][t + 1],
                                          **POSITION_TOL)
        assert missed > 0, map_name
