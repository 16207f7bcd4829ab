"""The arrays one compiled ``SMAXEnv`` step writes, allocated once per env (two sets, used in turn)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.smax.heuristic_enemy import HeuristicPolicyState
from envs.smax.state import SMAXState
from envs.smax.world import SMAXWorld


def state_fields(state: SMAXState) -> tuple[np.ndarray, ...]:
    """The fields of ``state`` in the order ``env_kernels.env_step_batch`` reads them."""
    return (state.unit_positions, state.unit_alive, state.unit_health, state.unit_weapon_cooldowns, state.unit_types,
            state.unit_teams, state.prev_movement_actions, state.prev_attack_actions, state.prev_actions, state.step,
            state.done)


@dataclass
class StepBuffers:
    """One step's outputs for B envs: ``state`` (its types and teams are those of the reset),
    ``rewards [B, 2]``, ``obs [B, N, obs_dim]``, ``avail_allies``, ``avail_enemies``,
    ``world_state [B, 12 N]`` and the heuristic's next ``policy_state``."""

    state: SMAXState
    rewards: np.ndarray
    obs: np.ndarray
    avail_allies: np.ndarray
    avail_enemies: np.ndarray
    world_state: np.ndarray
    policy_state: HeuristicPolicyState

    @classmethod
    def allocate(cls, world: SMAXWorld, batch: int) -> StepBuffers:
        n, na, ne = world.num_units, world.num_allies, world.num_enemies
        empty = np.empty
        state = SMAXState(
            unit_positions=empty((batch, n, 2), np.float32), unit_alive=empty((batch, n), bool),
            unit_teams=empty((batch, n), np.float32), unit_health=empty((batch, n), np.float32),
            unit_types=empty((batch, n), np.uint8), unit_weapon_cooldowns=empty((batch, n), np.float32),
            prev_movement_actions=empty((batch, n, 2), np.float32), prev_attack_actions=empty((batch, n), np.int32),
            prev_actions=empty((batch, n), np.int32), step=empty(batch, np.int32), done=empty(batch, bool),
        )
        return cls(state, empty((batch, 2), np.float32), empty((batch, n, world.obs_dim), np.float32),
                   empty((batch, na, world.num_ally_actions), np.uint8),
                   empty((batch, ne, world.num_enemy_actions), np.uint8), empty((batch, world.state_dim), np.float32),
                   HeuristicPolicyState(empty((batch, ne, 2), np.float32), empty((batch, ne), np.int64)))

    def next_state(self, previous: SMAXState) -> SMAXState:
        """The state written here, sharing ``previous``'s unit types and teams (set at reset)."""
        self.state.unit_types, self.state.unit_teams = previous.unit_types, previous.unit_teams
        return self.state
