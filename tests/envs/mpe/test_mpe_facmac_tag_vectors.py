"""mpe_facmac_tag against vectors from its sources' own code (benchmarks/generate_mpe_vectors.py).

* ``mpe_facmac_tag_jaxmarl.json``: the paper's code, corentinartaud/jaxmarl's
  ``simple_facmac_discrete`` (JaxMARL 0.0.2 + discrete actions) in its ``CTRolloutManager``: the
  team reward over all four agents, 26-step episodes, the prey among the network's agents.
* ``mpe_facmac_tag_facmac.json``: oxwhirl/facmac's particle env: velocity-first integration,
  reward[0], the predators' 48-entry state, 25-step episodes.

Each episode is replayed from the reference's start with its moves and its prey's recorded
forces (the sources' random streams are not numpy's), and every observation, team reward and
end flag is compared; the prey policy itself is compared on recorded uniforms. References are
float64; the tolerances are float32's. Each reading is also checked to fail on the other's.
"""
from __future__ import annotations

import numpy as np
import pytest
from mpe2._mpe_utils.core import Action

from envs.mpe.facmac_prey import prey_force
from envs.mpe.facmac_tag import N_PREDATORS, MPEFacmacTagEnv
from mpe_vectors import OBS_TOL, REWARD_TOL, field, load, place_at_rest, step_and_record

JAXMARL = load("mpe_facmac_tag_jaxmarl.json")
FACMAC = load("mpe_facmac_tag_facmac.json")
# The authors' pipeline, and FACMAC's, as env_args.
JAXMARL_ARGS = {"variant": "jaxmarl", "team_reward": "all_agents", "learners": "all_agents", "max_cycles": 26}
FACMAC_ARGS = {"variant": "facmac", "team_reward": "one_predator", "learners": "predators", "max_cycles": 25}


def replay(episode: dict, integrate: str | None = None, prey_moves: int | None = None, **env_args) -> dict:
    """Our env from the reference's start, driven by its moves and its prey's forces.

    Returns reset_obs [4, 16] (all agents), and per step: obs [T, N, 16], state [T, S], prey
    [T, 4] (position, velocity), reward [T], terminated / truncated [T]. ``integrate="mpe2"``
    puts mpe2's integration back into the world (for the checks that a reading is pinned);
    ``prey_moves`` replaces the recorded (ignored) prey action when the prey is a learner.
    """
    env = MPEFacmacTagEnv(batch_size=1, **env_args)
    env.reset(seed=0)
    raw = env.envs[0].unwrapped
    world = raw.world
    if integrate == "mpe2":
        world.integrate_state = type(world).integrate_state.__get__(world)
    place_at_rest(world, episode["start_pos"])
    forces = iter(step["prey_force"] for step in episode["steps"])

    def recorded_force(agent, w) -> Action:
        action = Action()
        action.u, action.c = np.array(next(forces), dtype=np.float64), np.zeros(w.dim_c)
        return action

    prey = world.agents[N_PREDATORS]
    prey.action_callback = recorded_force
    out = {"reset_obs": raw.scenario.observations(world), "obs": [], "state": [], "prey": [], "reward": [],
           "terminated": [], "truncated": []}
    for step in episode["steps"]:
        moves = list(step["actions"][:N_PREDATORS])
        if env.n_agents > N_PREDATORS:
            moves.append(step["actions"][N_PREDATORS] if prey_moves is None else prey_moves)
        step_and_record(env, moves, out)
        out["state"].append(env.get_state()[0])
        out["prey"].append(np.r_[prey.state.p_pos, prey.state.p_vel])
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("e", range(len(JAXMARL["episodes"])))
def test_jaxmarl_pipeline_reading_reproduces_the_authors_code(e):
    episode = JAXMARL["episodes"][e]
    ours = replay(episode, **JAXMARL_ARGS)
    np.testing.assert_allclose(ours["reset_obs"], episode["reset_obs"], **OBS_TOL)
    ref_obs = field(episode, "obs")  # [26, 4, 16]: predators, then the prey
    np.testing.assert_allclose(ours["obs"], ref_obs, **OBS_TOL)
    # CTRolloutManager's global state is the 4 raw observations (the generator checks it each step).
    np.testing.assert_allclose(ours["state"], ref_obs.reshape(len(ref_obs), -1), **OBS_TOL)
    np.testing.assert_allclose(ours["reward"], field(episode, "team_reward"), **REWARD_TOL)
    done = np.array([step["done"] for step in episode["steps"]])
    assert len(done) == JAXMARL["meta"]["max_steps"] + 1 == 26 and done.tolist() == [False] * 25 + [True]
    np.testing.assert_array_equal(ours["terminated"], done)
    np.testing.assert_array_equal(ours["truncated"], done)


def test_the_jaxmarl_vectors_pin_the_pipeline_reading():
    """What the authors' pipeline sums, feeds and counts, read off the vectors; and that each of
    the project's default choices gives something else on them."""
    meta = JAXMARL["meta"]
    assert meta["training_agents"] == ["adversary_0", "adversary_1", "adversary_2", "agent_0"]
    # The network sees 20 entries per agent, prey included: the 16 of the env + a 4-way one-hot id.
    first = JAXMARL["episodes"][0]
    pipeline_obs = np.array(first["pipeline_reset_obs"])
    assert meta["obs_size"] == 20 and pipeline_obs.shape == (4, 20)
    np.testing.assert_allclose(pipeline_obs[:, :16], first["reset_obs"], **OBS_TOL)
    np.testing.assert_array_equal(pipeline_obs[:, 16:], np.eye(4))
    np.testing.assert_allclose(first["pipeline_reset_state"], np.ravel(first["reset_obs"]), **OBS_TOL)
    contacts_seen = penalty_seen = False
    for episode in JAXMARL["episodes"]:
        rewards, team = field(episode, "rewards"), field(episode, "team_reward")
        np.testing.assert_allclose(team, rewards.sum(axis=1), rtol=1e-12)
        predators, prey = rewards[:, :N_PREDATORS], rewards[:, N_PREDATORS]
        assert (predators == predators[:, :1]).all() and (predators % 10 == 0).all()
        contacts = predators[:, 0] / 10
        penalty = -10 * contacts - prey  # the prey's boundary penalty, >= 0
        assert (penalty >= 0).all()
        # all_agents = 20 per contact minus the prey's penalty; predators = 30 per contact.
        np.testing.assert_allclose(team, 20 * contacts - penalty, rtol=1e-12, atol=1e-12)
        contacts_seen |= bool((contacts > 0).any())
        penalty_seen |= bool((penalty > 0).any())
    assert contacts_seen and penalty_seen  # so both other readings differ from these vectors
    episode = JAXMARL["episodes"][1]
    for wrong in ({"team_reward": "predators"}, {"team_reward": "one_predator"}):
        ours = replay(episode, **{**JAXMARL_ARGS, **wrong})
        assert not np.allclose(ours["reward"], field(episode, "team_reward"), **REWARD_TOL), wrong
    ours = replay(episode, **{**JAXMARL_ARGS, "max_cycles": 25})
    assert ours["terminated"][24] and not episode["steps"][24]["done"]


@pytest.mark.parametrize("team_reward", ["predators", "all_agents", "one_predator"])
def test_every_team_reward_sums_the_named_agents_rewards(team_reward):
    index = {"predators": slice(0, 3), "all_agents": slice(0, 4), "one_predator": slice(0, 1)}[team_reward]
    for episode in JAXMARL["episodes"]:
        ours = replay(episode, **{**JAXMARL_ARGS, "team_reward": team_reward})
        np.testing.assert_allclose(ours["reward"], field(episode, "rewards")[:, index].sum(axis=1), **REWARD_TOL)


def test_the_prey_as_a_learner_changes_nothing_but_the_batch():
    episode = JAXMARL["episodes"][0]
    base = replay(episode, **JAXMARL_ARGS)
    for prey_moves in (0, 3):
        other = replay(episode, prey_moves=prey_moves, **JAXMARL_ARGS)
        for key in base:
            np.testing.assert_array_equal(other[key], base[key])
    # As predators-only learners: the same world, the prey's part only in the state.
    predators_only = replay(episode, **{**JAXMARL_ARGS, "learners": "predators"})
    np.testing.assert_array_equal(predators_only["obs"], base["obs"][:, :N_PREDATORS])
    for key in ("state", "reward", "terminated"):
        np.testing.assert_array_equal(predators_only[key], base[key])


@pytest.mark.parametrize("e", range(len(FACMAC["episodes"])))
def test_facmac_reading_reproduces_facmac(e):
    episode = FACMAC["episodes"][e]
    ours = replay(episode, **FACMAC_ARGS)
    np.testing.assert_allclose(ours["reset_obs"][:N_PREDATORS], episode["reset_obs"], **OBS_TOL)
    ref_obs = field(episode, "obs")  # [25, 3, 16]
    np.testing.assert_allclose(ours["obs"], ref_obs, **OBS_TOL)
    # FACMAC's state: the 3 predators' observations, 48 entries.
    np.testing.assert_allclose(ours["state"], ref_obs.reshape(len(ref_obs), 48), **OBS_TOL)
    np.testing.assert_allclose(ours["prey"], field(episode, "prey_pos_vel"), **OBS_TOL)
    rewards = field(episode, "rewards")
    np.testing.assert_allclose(ours["reward"], rewards[:, 0], **REWARD_TOL)
    np.testing.assert_allclose(rewards[:, 0], field(episode, "team_reward"))
    assert (rewards > 0).any()  # contacts happen, so the reward is pinned
    # 25 steps, ended by FACMAC's episode_limit: a truncation, not a terminal.
    flags = [(s["done"], s["episode_limit"]) for s in episode["steps"]]
    assert flags == [(False, False)] * 24 + [(True, True)]
    np.testing.assert_array_equal(ours["terminated"], [False] * 24 + [True])
    np.testing.assert_array_equal(ours["truncated"], [False] * 24 + [True])
    # team_reward "predators" is FACMAC's np.sum(reward_n): three times its reward[0].
    summed = replay(episode, **{**FACMAC_ARGS, "team_reward": "predators"})
    np.testing.assert_allclose(summed["reward"], rewards.sum(axis=1), **REWARD_TOL)


def test_each_integration_order_fails_on_the_other_sources_vectors():
    """The predators' own velocities and positions (obs columns 0:4, never masked) tell the
    two orders apart: each source's vectors reject the other's."""
    facmac, jaxmarl = FACMAC["episodes"][0], JAXMARL["episodes"][0]
    mpe2_order = replay(facmac, integrate="mpe2", **FACMAC_ARGS)
    gap = np.abs(mpe2_order["obs"][..., :4] - field(facmac, "obs")[..., :4]).max()
    assert gap > 1e-2, gap
    velocity_first = replay(jaxmarl, **{**JAXMARL_ARGS, "variant": "facmac"})
    gap = np.abs(velocity_first["obs"][..., :4] - field(jaxmarl, "obs")[..., :4]).max()
    assert gap > 1e-2, gap


class _Replayed:
    """Stands in for a numpy Generator: ``uniform`` returns recorded draws, in order."""

    def __init__(self, *draws: list[float]) -> None:
        self._draws = [np.array(d, dtype=np.float64) for d in draws]

    def uniform(self, low: float, high: float, size: int) -> np.ndarray:
        draw = self._draws.pop(0)
        assert draw.shape == (size,) and low <= draw.min() and draw.max() <= high
        return draw


@pytest.mark.parametrize(("data", "variant"), [(JAXMARL, "jaxmarl"), (FACMAC, "facmac")])
def test_prey_force_on_the_sources_own_uniforms(data, variant):
    draws = [d for episode in data["episodes"] for d in episode["prey_draws"]]
    assert len(draws) == 4
    for draw in draws:
        pos = np.array(draw["pos"])
        ours = prey_force(pos[N_PREDATORS], 0.05, pos[:N_PREDATORS], np.full(N_PREDATORS, 0.075),
                          _Replayed(draw["lengths"], draw["turns"]), variant)
        assert np.any(ours != 0.0)
        if variant == "facmac":
            # FACMAC scores and returns float32; so does this reading: the same float, bit for bit.
            np.testing.assert_array_equal(ours, draw["force"])
        else:
            # JaxMARL rounds its choice to float32; this reading keeps float64.
            np.testing.assert_allclose(ours, draw["force"], rtol=0, atol=1e-7)
        other = prey_force(pos[N_PREDATORS], 0.05, pos[:N_PREDATORS], np.full(N_PREDATORS, 0.075),
                           _Replayed(draw["lengths"], draw["turns"]), "facmac" if variant == "jaxmarl" else "jaxmarl")
        assert np.abs(other - draw["force"]).max() > 1e-3
