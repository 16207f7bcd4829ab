"""Cooperative MPE tag with a fleeing prey: mpe2's ``simple_tag_v3`` as a batch env (``MPETagEnv``)."""
from __future__ import annotations

from typing import Any

import numpy as np
from mpe2 import simple_tag_v3
from pettingzoo import ParallelEnv

from envs.mpe.batch_env import MPEBatchEnv, parallel_env_fn
from envs.mpe.contact_forces import VectorisedContactForces
from envs.mpe.flee_prey import FleePolicy, PreyPhysics
from envs.mpe.observe_once import ObserveOncePerWorldState
from envs.multiagentenv import check_int, reject_unknown_env_args


class _TagRaw(ObserveOncePerWorldState, VectorisedContactForces, simple_tag_v3.raw_env):
    """mpe2's ``simple_tag_v3`` AEC env; each world state's observations are computed once,
    and the contact forces of a world step in one vectorised call."""


tag_parallel_env = parallel_env_fn(_TagRaw)


class MPETagEnv(MPEBatchEnv):
    """Cooperative predator-prey on mpe2 ``simple_tag_v3``: N learning predators vs 1 scripted prey.

    The prey (``agent_0``) flees the nearest predator (``envs.mpe.flee_prey.flee_actions``), reading
    positions and velocities from the observations. obs [B, N, 4+2L+2N+2] (16 for N = 3,
    L = 2), state [B, N*obs + prey obs] (62, = PettingZoo ``state()``), team reward = the
    predators' summed reward (each predator gets +10 per prey-predator contact). No ``won``.
    """

    def __init__(
        self,
        batch_size: int,
        n_agents: int = 3,
        n_obstacles: int = 2,
        max_cycles: int = 25,
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown, ["n_agents", "n_obstacles", "max_cycles"])
        n_agents = check_int("n_agents", n_agents, 1)
        n_obstacles = check_int("n_obstacles", n_obstacles, 0)
        max_cycles = check_int("max_cycles", max_cycles, 1)

        def make() -> ParallelEnv:
            return tag_parallel_env(
                num_good=1,
                num_adversaries=n_agents,
                num_obstacles=n_obstacles,
                max_cycles=max_cycles,
                continuous_actions=False,
            )

        super().__init__(batch_size, max_cycles, make, n_learners=n_agents)
        world = self.envs[0].unwrapped.world
        prey = world.agents[n_agents]
        self.prey_physics = PreyPhysics(
            accel=float(prey.accel),
            max_speed=None if prey.max_speed is None else float(prey.max_speed),
            dt=float(world.dt),
            damping=float(world.damping),
            mass=float(prey.mass),
        )
        # Predator obs: vel, pos (4), obstacles (2L), other predators (2(N-1)), prey (2), prey vel (2).
        # The policy reads whole state rows; it only uses columns of the predators' obs.
        prey_col, D = 4 + 2 * n_obstacles + 2 * (n_agents - 1), self.obs_shape
        self.prey_policy = FleePolicy(
            n_features=self.state_shape,
            offset_cols=[j * D + prey_col for j in range(n_agents)],
            pred_vel_cols=[j * D for j in range(n_agents)],
            prey_vel_col=D - 2,
            phys=self.prey_physics,
        )

    def _scripted_actions(self) -> np.ndarray:
        """The prey's flee move ``[B, 1]``, read off the predators' observations.

        A predator's obs holds its own velocity (columns 0:2), the prey's position relative to
        it and, last, the prey's velocity; the relative position was computed by mpe2 in
        float64, so it is more exact than a difference of two float32 positions.
        """
        return self.prey_policy(self._state)[:, None]
