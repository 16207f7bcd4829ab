"""The paper's Tag: FACMAC's partially observed predator-prey on mpe2's ``simple_tag`` world.

The world (3 predators ``adversary_0..2``, 1 prey ``agent_0``, 2 landmarks; sizes, accels, speed
limits, rewards) is mpe2's ``simple_tag`` scenario unchanged. What this scenario overrides is
what FACMAC changes: the prey is a world-scripted agent (``envs.mpe.facmac_prey``), observations
are masked beyond a view radius, every observation has 16 entries, and, in the ``"jaxmarl"``
variant, landmarks start in [-1, 1]^2 as in JaxMARL (mpe2 and FACMAC: [-0.9, 0.9]^2). The
``"facmac"`` variant also integrates as FACMAC's world does (velocity first, then position with
the new velocity; mpe2 and JaxMARL move the position with the old one) and its global state is
FACMAC's, the 3 predators' observations. See docs/envs.md for every choice where JaxMARL and
FACMAC differ, and for the env_args that rebuild each source's learning pipeline.
"""
from __future__ import annotations

import functools
from typing import Any

import numpy as np
from mpe2._mpe_utils.core import Action
from mpe2._mpe_utils.simple_env import SimpleEnv
from mpe2.simple_tag.simple_tag import ExtendedAgent, ExtendedWorld, Scenario
from pettingzoo import ParallelEnv

from envs.mpe.batch_env import MPEBatchEnv, parallel_env_fn
from envs.mpe.contact_forces import VectorisedContactForces
from envs.mpe.facmac_prey import VARIANTS, prey_force
from envs.mpe.observe_once import ObserveOncePerWorldState
from envs.multiagentenv import check_int, reject_unknown_env_args

N_PREDATORS, N_LANDMARKS = 3, 2
# Own velocity and position, landmarks, the 3 other agents, the prey's velocity.
OBS_DIM = 4 + 2 * N_LANDMARKS + 2 * N_PREDATORS + 2
# team_reward: which agents' rewards are summed. "predators": the 3 predators (30 per contact);
# "all_agents": the 4 agents, prey included (JaxMARL's CTRolloutManager with no training_agents:
# 20 per contact minus the prey's boundary penalty); "one_predator": adversary_0's alone (FACMAC's
# runner takes reward[0]: 10 per contact).
TEAM_REWARDS = ("predators", "all_agents", "one_predator")
# learners: the agents the batch hands to the learner. "all_agents" adds the prey as a 4th agent
# whose action is taken and ignored, as JaxMARL's Q-learning baselines run SimpleFacmacMPE.
LEARNERS = ("predators", "all_agents")
# mpe2's simple_tag gives every predator this much, unshaped, for each (predator, prey) contact
# of a step (``Scenario.adversary_reward``), whichever predator touches the prey.
CONTACT_REWARD = 10.0


def integrate_velocity_first(world: ExtendedWorld, p_force: list[Any]) -> None:
    """FACMAC's ``World.integrate_state`` (oxwhirl/facmac's ``core.py``, in its envs/particle folder).

    Per movable entity: ``v <- v * (1 - damping) + F / m * dt``, clipped to its ``max_speed``,
    and only then ``p <- p + v * dt`` with the new velocity. mpe2 (and JaxMARL) move the position
    with the old velocity first, so there an action first moves an agent one step later.
    """
    for entity, force in zip(world.entities, p_force):
        if not entity.movable:
            continue
        state = entity.state
        state.p_vel = state.p_vel * (1 - world.damping)
        if force is not None:
            state.p_vel = state.p_vel + (force / entity.mass) * world.dt
        if entity.max_speed is not None:
            speed = np.sqrt(np.square(state.p_vel[0]) + np.square(state.p_vel[1]))
            if speed > entity.max_speed:
                state.p_vel = state.p_vel / speed * entity.max_speed
        state.p_pos += state.p_vel * world.dt  # in place, as both FACMAC and mpe2 move it


def _seen(sq_norms: np.ndarray, view_radius: float, variant: str) -> np.ndarray:
    """Squared norms [A, K] of each agent's offsets to one group -> which of the K each sees [A, K].

    FACMAC sees each entity within the radius (norm <= radius). JaxMARL takes the norm of the
    whole flattened group, so a group is seen entirely or not at all.
    """
    if variant == "jaxmarl":
        return np.broadcast_to(sq_norms.sum(axis=1, keepdims=True) <= view_radius**2, sq_norms.shape)
    return sq_norms <= view_radius**2


class FacmacTagScenario(Scenario):
    """mpe2's tag scenario with FACMAC's scripted prey and view-radius observations.

    Observation of every agent, 16 entries: own velocity (2), own position (2), landmarks
    relative to it (4), the other agents relative to it in agent order (6: for a predator the
    other predators then the prey), the prey's velocity (2; zeros for the prey itself). Unseen
    positions, and the prey's velocity when the prey is unseen, are zeros.
    """

    def __init__(self, variant: str, view_radius: float) -> None:
        super().__init__()
        self.variant = variant
        self.view_radius = view_radius
        self.rng: np.random.Generator | None = None
        # Per agent index, the indices of the other agents (predators and prey), in order.
        self._others = np.array([[j for j in range(N_PREDATORS + 1) if j != i] for i in range(N_PREDATORS + 1)])

    def make_world(self) -> ExtendedWorld:
        world = super().make_world(num_good=1, num_adversaries=N_PREDATORS, num_obstacles=N_LANDMARKS)
        world.agents[N_PREDATORS].action_callback = self._prey_action
        return world

    def reset_world(self, world: ExtendedWorld, np_random: np.random.Generator) -> None:
        super().reset_world(world, np_random)
        # The prey samples from the env's generator, which PettingZoo's reset(seed) re-seeds.
        self.rng = np_random
        if self.variant == "jaxmarl":
            for landmark in world.landmarks:
                landmark.state.p_pos = np_random.uniform(-1.0, 1.0, world.dim_p)

    def _prey_action(self, prey: ExtendedAgent, world: ExtendedWorld) -> Action:
        predators = world.agents[:N_PREDATORS]
        action = Action()
        action.u = prey_force(
            prey.state.p_pos,
            prey.size,
            np.array([p.state.p_pos for p in predators]),
            np.array([p.size for p in predators]),
            self.rng,
            self.variant,
        )
        action.c = np.zeros(world.dim_c)
        return action

    def observations(self, world: ExtendedWorld) -> np.ndarray:
        """Every agent's observation at once: [4, 16] float64, agents in world order."""
        n_agents = len(world.agents)
        pos = np.array([e.state.p_pos for e in world.entities])  # [4 + L, 2]
        rel = pos[None, :, :] - pos[:n_agents, None, :]  # rel[i, k] = entity k relative to agent i
        sq = np.einsum("ikd,ikd->ik", rel, rel)
        rows = np.arange(n_agents)[:, None]
        landmarks_seen = _seen(sq[:, n_agents:], self.view_radius, self.variant)  # [4, L]
        others_seen = _seen(sq[rows, self._others], self.view_radius, self.variant)  # [4, 3]
        obs = np.zeros((n_agents, OBS_DIM))
        obs[:, 0:2] = [a.state.p_vel for a in world.agents]
        obs[:, 2:4] = pos[:n_agents]
        obs[:, 4 : 4 + 2 * N_LANDMARKS] = np.where(
            landmarks_seen[..., None], rel[:, n_agents:], 0.0
        ).reshape(n_agents, -1)
        obs[:, 4 + 2 * N_LANDMARKS : OBS_DIM - 2] = np.where(
            others_seen[..., None], rel[rows, self._others], 0.0
        ).reshape(n_agents, -1)
        # A predator sees the prey's velocity with the prey (the last of its others).
        prey_seen = others_seen[:N_PREDATORS, -1:]
        obs[:N_PREDATORS, OBS_DIM - 2 :] = np.where(prey_seen, world.agents[N_PREDATORS].state.p_vel, 0.0)
        return obs

    def observation(self, agent: ExtendedAgent, world: ExtendedWorld) -> np.ndarray:
        """One agent's observation [16] float64: its row of ``observations``."""
        return self.observations(world)[world.agents.index(agent)]


class _FacmacTagRaw(ObserveOncePerWorldState, VectorisedContactForces, SimpleEnv):
    """The PettingZoo AEC env of one FACMAC tag world (discrete actions)."""

    def __init__(self, variant: str, view_radius: float, max_cycles: int, render_mode: str | None = None) -> None:
        scenario = FacmacTagScenario(variant, view_radius)
        super().__init__(
            scenario=scenario,
            world=scenario.make_world(),
            max_cycles=max_cycles,
            render_mode=render_mode,
            continuous_actions=False,
        )
        self.metadata["name"] = "facmac_tag"
        if variant == "facmac":
            self.world.integrate_state = functools.partial(integrate_velocity_first, self.world)

    def _observe_all(self) -> dict[str, np.ndarray]:
        """The four observations of the current world state in one vectorised call."""
        rows = self.scenario.observations(self.world).astype(np.float32)
        return {agent.name: row for agent, row in zip(self.world.agents, rows)}


parallel_env = parallel_env_fn(_FacmacTagRaw)


def _check_choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``; else ValueError naming ``key`` and the allowed values."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{key} must be one of {list(allowed)}, got {value!r}")
    return value


class MPEFacmacTagEnv(MPEBatchEnv):
    """The paper's Tag, batched: 3 learning predators vs FACMAC's scripted prey.

    obs [B, N, 16] (layout in ``FacmacTagScenario``): N = 3 predators, or 4 with
    ``learners="all_agents"`` (the prey last; its action is validated and ignored). state: the
    4 PettingZoo agents' observations, predators then prey, [B, 64] (``"jaxmarl"``: as JaxMARL's
    ``CTRolloutManager`` builds it), or the 3 predators' [B, 48] (``"facmac"``: FACMAC's
    ``get_state``). team reward: ``team_reward`` (``TEAM_REWARDS``), by default the predators'
    sum, 3 x 10 per predator-prey contact. Episodes end by truncation after ``max_cycles`` steps
    (JaxMARL's episodes are 26: ``max_cycles=26``); no ``won``. ``variant`` picks JaxMARL's or
    FACMAC's reading of the prey, the masks, the landmarks' start and the integration
    (``envs.mpe.facmac_prey``, ``integrate_velocity_first``); ``view_radius`` may be inf.
    ``info["episode_stats"]["prey_contacts"]`` [B] float64: the step's predator-prey contacts,
    the same count under every ``team_reward`` (``_episode_stats``).
    """

    def __init__(
        self,
        batch_size: int,
        variant: str = "jaxmarl",
        view_radius: float = 1.5,
        max_cycles: int = 25,
        team_reward: str = "predators",
        learners: str = "predators",
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown,
                                ["variant", "view_radius", "max_cycles", "team_reward", "learners"])
        variant = _check_choice("variant", variant, VARIANTS)
        if isinstance(view_radius, bool) or not isinstance(view_radius, (int, float)) or not view_radius > 0:
            raise ValueError(f"view_radius must be a number > 0 (inf: full view), got {view_radius!r}")
        max_cycles = check_int("max_cycles", max_cycles, 1)
        self.team_reward = _check_choice("team_reward", team_reward, TEAM_REWARDS)
        self.learners = _check_choice("learners", learners, LEARNERS)
        self.variant = variant
        self.view_radius = float(view_radius)

        def make() -> ParallelEnv:
            return parallel_env(variant=variant, view_radius=self.view_radius, max_cycles=max_cycles)

        n_learners = N_PREDATORS + 1 if learners == "all_agents" else N_PREDATORS
        super().__init__(batch_size, max_cycles, make, n_learners=n_learners)
        self._reward_names = {
            "predators": self._all_names[:N_PREDATORS],
            "all_agents": list(self._all_names),
            "one_predator": self._all_names[:1],
        }[team_reward]
        if variant == "facmac":
            self._use_state_columns(N_PREDATORS * OBS_DIM)
        self._stat_agents = self._all_names[:1]  # adversary_0, for _episode_stats
        self._prey_noop = np.zeros((self.batch_size, 1), dtype=np.int64)

    def _episode_stats(self, agent_rewards: np.ndarray) -> dict[str, np.ndarray]:
        """``{"prey_contacts": [B] float64}``: adversary_0's own reward ``agent_rewards[:, 0]``
        over ``CONTACT_REWARD``, the step's number of (predator, prey) contacts.

        Taken from one predator's reward, not the team reward, so that it is the same yardstick
        under every ``team_reward`` (``all_agents``' team reward also holds the prey's boundary
        penalty). The reward is an exact multiple of 10, so the division is exact.
        """
        return {"prey_contacts": agent_rewards[:, 0] / CONTACT_REWARD}

    def _scripted_actions(self) -> np.ndarray:
        """PettingZoo wants an action for the prey too; its world callback overrides it."""
        return self._prey_noop
