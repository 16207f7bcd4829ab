"""The paper's Tag: FACMAC's partially observed predator-prey on mpe2's ``simple_tag`` world.

The world (3 predators ``adversary_0..2``, 1 prey ``agent_0``, 2 landmarks; sizes, accels, speed
limits, rewards, physics) is mpe2's ``simple_tag`` scenario unchanged. What this scenario
overrides is what FACMAC changes: the prey is a world-scripted agent (``envs.mpe_facmac_prey``),
observations are masked beyond a view radius, every observation has 16 entries, and, in the
``"jaxmarl"`` variant, landmarks start in [-1, 1]^2 as in JaxMARL (mpe2 and FACMAC: [-0.9, 0.9]^2).
See docs/envs.md for every choice where JaxMARL and FACMAC differ.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from mpe2._mpe_utils.core import Action
from mpe2._mpe_utils.simple_env import SimpleEnv
from mpe2.simple_tag.simple_tag import ExtendedAgent, ExtendedWorld, Scenario
from pettingzoo import ParallelEnv

from envs.mpe import _MPEBatchEnv, parallel_env_fn
from envs.mpe_contact_forces import VectorisedContactForces
from envs.mpe_facmac_prey import VARIANTS, prey_force
from envs.mpe_observe_once import ObserveOncePerWorldState
from envs.multiagentenv import check_int, reject_unknown_env_args

N_PREDATORS, N_LANDMARKS = 3, 2
# Own velocity and position, landmarks, the 3 other agents, the prey's velocity.
OBS_DIM = 4 + 2 * N_LANDMARKS + 2 * N_PREDATORS + 2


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

    def _observe_all(self) -> dict[str, np.ndarray]:
        """The four observations of the current world state in one vectorised call."""
        rows = self.scenario.observations(self.world).astype(np.float32)
        return {agent.name: row for agent, row in zip(self.world.agents, rows)}


parallel_env = parallel_env_fn(_FacmacTagRaw)


class MPEFacmacTagEnv(_MPEBatchEnv):
    """The paper's Tag, batched: 3 learning predators vs FACMAC's scripted prey.

    obs [B, 3, 16] (layout in ``FacmacTagScenario``); state [B, 64] = the 4 PettingZoo agents'
    observations (predators, then the prey), as JaxMARL's ``CTRolloutManager`` builds it;
    team reward = the predators' summed reward, 3 x 10 per predator-prey contact. Episodes end
    by truncation after ``max_cycles`` steps; no ``won``. ``variant`` picks JaxMARL's or FACMAC's
    reading of the prey and the masks (``envs.mpe_facmac_prey``); ``view_radius`` may be inf.
    """

    def __init__(
        self,
        batch_size: int,
        variant: str = "jaxmarl",
        view_radius: float = 1.5,
        max_cycles: int = 25,
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown, ["variant", "view_radius", "max_cycles"])
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
        if isinstance(view_radius, bool) or not isinstance(view_radius, (int, float)) or not view_radius > 0:
            raise ValueError(f"view_radius must be a number > 0 (inf: full view), got {view_radius!r}")
        max_cycles = check_int("max_cycles", max_cycles, 1)
        self.variant = variant
        self.view_radius = float(view_radius)

        def make() -> ParallelEnv:
            return parallel_env(variant=variant, view_radius=self.view_radius, max_cycles=max_cycles)

        super().__init__(batch_size, max_cycles, make, n_learners=N_PREDATORS)
        self._prey_noop = np.zeros((self.batch_size, 1), dtype=np.int64)

    def _scripted_actions(self) -> np.ndarray:
        """PettingZoo wants an action for the prey too; its world callback overrides it."""
        return self._prey_noop

