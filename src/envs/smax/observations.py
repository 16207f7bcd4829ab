"""unit_list observations, the global world state and avail masks of a batch of SMAX worlds."""
from __future__ import annotations

import numpy as np

from envs.smax.state import SMAXState

N_UNIT_FEATURES = 13  # health, rel x, rel y, last move x, last move y, last_targeted, cooldown, type one-hot (6)
N_OWN_FEATURES = 10  # health, x, y, cooldown, type one-hot (6)
N_STATE_FEATURES = 10  # per unit in the world state: health, raw x, raw y, raw cooldown, type one-hot (6)
N_MOVE_ACTIONS = 5  # north, east, south, west, stop
# Batches of more than this many observer-slot pairs (B N^2) are observed in blocks of envs.
_PAIRS_PER_BLOCK = 1 << 17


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
    constants (max health, sight range, base weapon cooldown, attack range).
    """

    def __init__(self, num_allies: int, num_enemies: int, health: np.ndarray, sight: np.ndarray,
                 cooldown: np.ndarray, map_width: float, map_height: float, see_enemy_actions: bool,
                 attack_range: np.ndarray) -> None:
        self.num_allies, self.num_enemies = num_allies, num_enemies
        self.num_units = n = num_allies + num_enemies
        self.slots = slot_order(num_allies, num_enemies)
        team = np.arange(n) >= num_allies
        same_team = team[self.slots] == team[:, None]
        # [N, N-1] 1 where a slot's last actions are hidden (opponents, see_enemy_actions=False)
        self._hidden_offset = None if see_enemy_actions else (~same_team).astype(np.int64)
        self._rows_cache: dict[int, np.ndarray] = {}
        self._index_cache: dict[tuple, np.ndarray] = {}
        num_actions = np.where(team, N_MOVE_ACTIONS + num_allies, N_MOVE_ACTIONS + num_enemies)
        self._inv_last_action = (1.0 / (num_actions - 1)).astype(np.float32)
        self._health = health
        self._attack_range = attack_range
        self._one_hot = np.eye(len(health), dtype=np.float32)
        self._type_table = np.concatenate(
            [(1.0 / health)[:, None], (1.0 / cooldown)[:, None], sight[:, None], (1.0 / sight)[:, None], self._one_hot],
            axis=1,
        ).astype(np.float32)
        self._observers = {None: slice(0, n), 0: slice(0, num_allies), 1: slice(num_allies, n)}
        self._zero, self._one = np.float32(0.0), np.float32(1.0)
        self._map_size = np.asarray([map_width, map_height], dtype=np.float32)
        self.obs_dim = N_UNIT_FEATURES * (n - 1) + N_OWN_FEATURES
        self.state_dim = (N_STATE_FEATURES + 2) * n

    def unit_list(self, state: SMAXState, team: int | None = None) -> np.ndarray:
        """Observations ``[B, n_observers, obs_dim]`` float32 of the allies (team 0), the
        enemies (team 1) or all N units (None), each observer in its own slot order.

        Every slot is one gathered row of a per-unit feature table: the unit's row when it is
        visible, a zero row when not, so visibility costs no pass over the whole output.
        The result is a view of a ``[B, n_observers, 13 N]`` buffer (not C-contiguous).
        """
        return self._unit_list(state, team, False)

    def unit_list_and_avail(self, state: SMAXState, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(unit_list(state), *avail_actions(state))`` with the avail masks built from the
        observation's distances (the same float32 values, so the same masks), in one pass.

        ``out``: an optional ``[B, N, N, 13]`` float32 buffer the observations are written into
        (and a view of which is returned), e.g. reused from the previous step to spare the
        page faults of a fresh large array.
        """
        return self._unit_list(state, None, True, out)

    def _unit_list(self, state: SMAXState, team: int | None, with_avail: bool, out: np.ndarray | None = None):
        """``unit_list`` (and the avail masks): large batches of large maps in blocks of envs
        (about ``_PAIRS_PER_BLOCK`` observer-slot pairs each) written into one output buffer."""
        batch, n = state.unit_alive.shape
        block = max(1, _PAIRS_PER_BLOCK // (n * n))
        n_obs = len(self.slots[self._observers[team]])
        if out is not None and (out.shape != (batch, n_obs, n, N_UNIT_FEATURES) or out.dtype != np.float32):
            raise ValueError(f"out must be a float32 array of shape {(batch, n_obs, n, N_UNIT_FEATURES)}")
        if batch <= block:
            return self._unit_list_block(state, team, with_avail, out)
        gathered = np.empty((batch, n_obs, n, N_UNIT_FEATURES), dtype=np.float32) if out is None else out
        count = -(-batch // block)
        size = -(-batch // count)
        parts = [self._unit_list_block(state.index(slice(a, a + size)), team, with_avail, gathered[a : a + size])
                 for a in range(0, batch, size)]
        obs = gathered.reshape(batch, n_obs, n * N_UNIT_FEATURES)[..., : self.obs_dim]
        if not with_avail:
            return obs
        return obs, np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])

    def _unit_list_block(self, state: SMAXState, team: int | None, with_avail: bool, out: np.ndarray | None):
        observers = self._observers[team]
        slots = self.slots[observers]
        types = state.unit_types
        pos = state.unit_positions
        alive = state.unit_alive
        batch, n = alive.shape
        per_type = self._type_table[types]  # [B, N, 10]: 1 / max health, 1 / cooldown, sight, 1 / sight, one-hot

        # rows 0..BN-1: features of each unit (columns 1-2 are written per slot below); then,
        # with hidden enemy actions, a copy without last actions; then each unit's own
        # features (10 columns, zeros if dead, 3 columns of padding); the last row: zeros
        copies = 1 if self._hidden_offset is None else 2
        own_start = copies * batch * n
        flat = np.empty((own_start + batch * n + 1, N_UNIT_FEATURES), dtype=np.float32)
        table = flat[: batch * n].reshape(batch, n, N_UNIT_FEATURES)
        table[..., 0] = state.unit_health * per_type[..., 0]
        table[..., 3:5] = state.prev_movement_actions
        table[..., 5] = state.prev_attack_actions * self._inv_last_action
        cooldown = table[..., 6]
        np.multiply(state.unit_weapon_cooldowns, per_type[..., 1], out=cooldown)
        np.minimum(np.maximum(cooldown, self._zero, out=cooldown), self._one, out=cooldown)
        table[..., 7:] = per_type[..., 4:]
        if copies == 2:
            flat[batch * n : own_start] = flat[: batch * n]
            flat[batch * n : own_start, 3:6] = 0.0
        own = flat[own_start:-1].reshape(batch, n, N_UNIT_FEATURES)
        own[..., 0] = table[..., 0]
        np.divide(pos, self._map_size, out=own[..., 1:3])
        own[..., 3] = cooldown
        own[..., 4:10] = table[..., 7:]
        own[..., 10:] = 0.0
        own *= alive[..., None]
        flat[-1] = 0.0

        x, y = pos[..., 0], pos[..., 1]
        own_alive = alive[:, observers]
        sight = per_type[:, observers, 2]
        dx = x.take(slots, axis=1) - x[:, observers, None]
        dy = y.take(slots, axis=1) - y[:, observers, None]
        dist = np.sqrt(dx * dx + dy * dy)
        visible = (dist < sight[..., None]) & alive.take(slots, axis=1) & own_alive[:, :, None]
        rows = slots + self._batch_rows(batch)
        if copies == 2:
            rows = rows + self._hidden_offset[observers] * (batch * n)
        # one gather fills every slot and the own features: [B, n_obs, N, 13], whose first
        # obs_dim values of each observer are its observation
        index = self._gather_index(batch, team, own_start)
        slot_index = index[..., :-1]
        slot_index[...] = flat.shape[0] - 1
        np.copyto(slot_index, rows, where=visible)
        n_obs = own_alive.shape[1]
        gathered = np.empty((batch, n_obs, n, N_UNIT_FEATURES), dtype=np.float32) if out is None else out
        flat.take(index, axis=0, out=gathered, mode="clip")
        seen = gathered[:, :, :-1]
        inv_sight = per_type[:, observers, 3, None] * visible
        np.multiply(dx, inv_sight, out=seen[..., 1])
        np.multiply(dy, inv_sight, out=seen[..., 2])
        # a view (rows of N * 13 values, the first obs_dim used): no copy of the big array
        obs = gathered.reshape(batch, n_obs, n * N_UNIT_FEATURES)[..., : self.obs_dim]
        if not with_avail:
            return obs
        # attack slot k of a unit is its opposing-team slot k; |d| as in avail_actions ((-d)^2 = d^2)
        na = self.num_allies
        hits = (dist < self._attack_range[types][..., None]) & alive.take(slots, axis=1) & own_alive[:, :, None]
        ally_hits = hits[:, :na, na - 1:]
        enemy_hits = hits[:, na:, n - na - 1:]
        return obs, self._mask(alive[:, :na], ally_hits), self._mask(alive[:, na:], enemy_hits)

    def _gather_index(self, batch: int, team: int | None, own_start: int) -> np.ndarray:
        """``[B, n_obs, N]`` int64 rows of the flat feature table: slots (filled per call), then
        the observer's own-features row (fixed). Cached per (B, team); reused by every call."""
        key = (batch, team, own_start)
        index = self._index_cache.get(key)
        if index is None:
            observers = np.arange(self.num_units)[self._observers[team]]
            index = np.empty((batch, len(observers), self.num_units), dtype=np.int64)
            index[..., -1] = own_start + (np.arange(batch) * self.num_units)[:, None] + observers
            self._index_cache[key] = index
        return index

    def _batch_rows(self, batch: int) -> np.ndarray:
        """``[B, 1, 1]`` offsets b * N of each env's first row in the flat feature table (cached)."""
        rows = self._rows_cache.get(batch)
        if rows is None:
            rows = self._rows_cache[batch] = (np.arange(batch) * self.num_units)[:, None, None]
        return rows

    def world_state(self, state: SMAXState) -> np.ndarray:
        """Global state ``[B, 12 N]`` float32: per unit (zeros if dead) health / max, raw x,
        raw y, raw cooldown (seconds, unclipped), type one-hot; then N teams; then N types."""
        types = state.unit_types
        batch, n = types.shape
        per_unit = np.empty((batch, n, N_STATE_FEATURES), dtype=np.float32)
        per_unit[..., 0] = state.unit_health / self._health[types]
        per_unit[..., 1:3] = state.unit_positions
        per_unit[..., 3] = state.unit_weapon_cooldowns
        per_unit[..., 4:] = self._one_hot[types]
        per_unit *= state.unit_alive[..., None]
        return np.concatenate(
            [per_unit.reshape(batch, -1), state.unit_teams.astype(np.float32), types.astype(np.float32)], axis=1
        )

    def avail_actions(self, state: SMAXState) -> tuple[np.ndarray, np.ndarray]:
        """uint8 masks ``(allies [B, n_allies, 5 + n_enemies], enemies [B, n_enemies, 5 + n_allies])``.

        Stop (4) is always 1; moves need the unit alive; attack slot k needs the unit and its
        target alive and the centre distance strictly below the unit's attack range (the
        weapon cooldown is not looked at).
        """
        na = self.num_allies
        pos, alive, types = state.unit_positions, state.unit_alive, state.unit_types
        delta = pos[:, :na, None, :] - pos[:, None, na:, :]  # [B, na, ne, 2]
        dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
        rng = self._attack_range[types]
        pair_alive = alive[:, :na, None] & alive[:, None, na:]
        ally_hits = pair_alive & (dist < rng[:, :na, None])
        enemy_hits = pair_alive.transpose(0, 2, 1) & (dist.transpose(0, 2, 1) < rng[:, na:, None])
        return self._mask(alive[:, :na], ally_hits), self._mask(alive[:, na:], enemy_hits[:, :, ::-1])

    @staticmethod
    def _mask(alive: np.ndarray, attackable: np.ndarray) -> np.ndarray:
        batch, n, n_targets = attackable.shape
        mask = np.empty((batch, n, N_MOVE_ACTIONS + n_targets), dtype=np.uint8)
        mask[..., :4] = alive[..., None]
        mask[..., 4] = 1
        mask[..., N_MOVE_ACTIONS:] = attackable
        return mask
