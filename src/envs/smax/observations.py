"""unit_list observations, the global world state and avail masks of a batch of SMAX worlds.

The rules live in the compiled kernels of ``envs.smax.observation_kernels``; ``Observer`` holds
the per-world tables they read.
"""
from __future__ import annotations

import numpy as np

from envs.smax.observation_kernels import (
    N_MOVE_ACTIONS,
    N_OWN_FEATURES,
    N_STATE_FEATURES,
    N_UNIT_FEATURES,
    N_UNIT_FEATURES_002,
    observe_batch,
    world_state_batch,
)
from envs.smax.state import SMAXState

__all__ = ["N_MOVE_ACTIONS", "N_OWN_FEATURES", "N_STATE_FEATURES", "N_UNIT_FEATURES", "N_UNIT_FEATURES_002", "Observer",
           "slot_order"]


def slot_order(num_allies: int, num_enemies: int) -> np.ndarray:
    """``[N, N-1]`` int64: unit index seen in each observation slot of each unit.

    Allies see the other allies in increasing order, then enemies 0..n_enemies-1. Enemies see
    the other enemies in decreasing order, then allies n_allies-1..0, so that an enemy's
    opposing-team slot k is its attack slot k (enemy attack slot k targets ally n_allies-1-k).
    """
    n = num_allies + num_enemies
    rows = []
    for i in range(num_allies):
        rows.append([j for j in range(num_allies) if j != i] + list(range(num_allies, n)))
    for i in range(num_allies, n):
        rows.append([j for j in range(n - 1, num_allies - 1, -1) if j != i] + list(range(num_allies - 1, -1, -1)))
    return np.asarray(rows, dtype=np.int64).reshape(n, n - 1)


class Observer:
    """Builds observations, world states and avail masks, with per-world tables precomputed.

    ``health``, ``sight``, ``cooldown``, ``attack_range``: the world's per-type ``[6]`` float32
    constants (max health, sight range, base weapon cooldown, attack range). ``raw_features``:
    jaxmarl 0.0.2's observation (11 features per other unit, raw last action and cooldowns)
    instead of 0.2.0's (13, normalised). Every method takes a state whose fields have the dtypes
    of ``SMAXState`` (``SMAXState.canonical``).
    """

    def __init__(self, num_allies: int, num_enemies: int, health: np.ndarray, sight: np.ndarray,
                 cooldown: np.ndarray, map_width: float, map_height: float, see_enemy_actions: bool,
                 attack_range: np.ndarray, raw_features: bool = False) -> None:
        self.num_allies, self.num_enemies = num_allies, num_enemies
        self.num_units = n = num_allies + num_enemies
        self.slots = slot_order(num_allies, num_enemies)
        team = np.arange(n) >= num_allies
        same_team = team[self.slots] == team[:, None]
        # [N, N-1] True where a slot's last actions are hidden (opponents, see_enemy_actions=False)
        self._hidden = np.zeros_like(same_team) if see_enemy_actions else ~same_team
        num_actions = np.where(team, N_MOVE_ACTIONS + num_allies, N_MOVE_ACTIONS + num_enemies)
        self._inv_last_action = (1.0 / (num_actions - 1)).astype(np.float32)
        self._health = np.asarray(health, dtype=np.float32)
        one = np.float32(1.0)
        # columns: observation_kernels.INV_HEALTH, INV_COOLDOWN, SIGHT, INV_SIGHT, ATTACK_RANGE
        self._table = np.ascontiguousarray(
            np.stack([one / self._health, one / cooldown, sight, one / sight, attack_range], axis=1), dtype=np.float32)
        self._observers = {None: slice(0, n), 0: slice(0, num_allies), 1: slice(num_allies, n)}
        self._map_size = np.asarray([map_width, map_height], dtype=np.float32)
        self.raw_features = bool(raw_features)
        # the order of env_kernels.env_step_batch's observer tuple
        self.kernel_constants = (self.slots, self._hidden, self._table, self._inv_last_action, self._map_size,
                                 self._health, self.raw_features)
        # features per other unit
        self.unit_features = N_UNIT_FEATURES_002 if self.raw_features else N_UNIT_FEATURES
        self.obs_dim = self.unit_features * (n - 1) + N_OWN_FEATURES
        self.state_dim = (N_STATE_FEATURES + 2) * n

    def observe(self, state: SMAXState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(obs [B, N, obs_dim] float32 of all N units, avail_allies [B, n_allies, 5 +
        n_enemies] uint8, avail_enemies [B, n_enemies, 5 + n_allies] uint8)`` in one pass.

        Each unit sees its own team first, then the opposing team (``slot_order``); attack slot
        k of a unit is its opposing-team slot k. Stop (4) is always available, moves need the
        unit alive, attacks need both alive and the target strictly inside the attack range
        (the weapon cooldown is not looked at).
        """
        return observe_batch(
            state.unit_positions, state.unit_alive, state.unit_health, state.unit_types,
            state.unit_weapon_cooldowns, state.prev_movement_actions, state.prev_attack_actions, state.prev_actions,
            self.slots, self._hidden, self._table, self._inv_last_action, self._map_size, self.raw_features,
            self.num_allies,
        )

    def unit_list(self, state: SMAXState, team: int | None = None) -> np.ndarray:
        """Observations ``[B, n_observers, obs_dim]`` float32 of the allies (team 0), the
        enemies (team 1) or all N units (None), each observer in its own slot order."""
        obs = self.observe(state)[0]
        return obs if team is None else np.ascontiguousarray(obs[:, self._observers[team]])

    def world_state(self, state: SMAXState) -> np.ndarray:
        """Global state ``[B, 12 N]`` float32: per unit (zeros if dead) health / max, raw x,
        raw y, raw cooldown (seconds, unclipped), type one-hot; then N teams; then N types."""
        return world_state_batch(state.unit_positions, state.unit_alive, state.unit_health, state.unit_types,
                                 state.unit_weapon_cooldowns, state.unit_teams, self._health)

    def avail_actions(self, state: SMAXState) -> tuple[np.ndarray, np.ndarray]:
        """uint8 masks ``(allies [B, n_allies, 5 + n_enemies], enemies [B, n_enemies, 5 + n_allies])``
        (see ``observe``)."""
        _, allies, enemies = self.observe(state)
        return allies, enemies
