"""SMAX's unit snapshot: the per-unit arrays its observations and world state are a function of.

The replay buffer's ``buffer_obs_dtype: units`` stores this snapshot per time slot (28 bytes per
unit, 57 units on 27m_vs_30m, against 27 x 738 observation bytes as uint8 codes) and rebuilds
obs and state from it when a batch is read, with the env's own compiled observer
(``snapshot_kernels.rebuild_batch``).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from envs.multiagentenv import UnitSnapshotRebuilder
from envs.smax.snapshot_kernels import rebuild_batch
from envs.smax.state import SMAXState

if TYPE_CHECKING:
    from envs.smax.world import SMAXWorld

# marks a slot a snapshot was written to: the rebuild leaves the others zero, as stored
# obs/state are there (a real situation can have every unit dead, so unit_alive cannot tell)
TAKEN = "unit_snapshot_taken"


class SMAXRebuilder(UnitSnapshotRebuilder):
    """The observer constants of one SMAX world and the snapshot layout (N units):

    unit_positions [N, 2], unit_health [N], unit_weapon_cooldowns [N] float32; unit_alive [N]
    bool; unit_types [N] uint8; unit_snapshot_taken [1] uint8; then what the observations read
    of the last actions: prev_movement_actions [N, 2] float32 and prev_attack_actions [N] int32
    (jaxmarl 0.2.0), or prev_actions [N] int32 (``jaxmarl_version="0.0.2"``). Unit teams are not
    stored: the same in every episode of a map. Rebuilds obs ``[n_allies, obs_dim]`` and state
    ``[12 N]``.
    """

    def __init__(self, world: SMAXWorld) -> None:
        n = world.num_units
        self.map_name = world.map_name
        self.num_allies = world.num_allies
        # slots, hidden, obs_table, inv_last_action, map_size, max_health, raw_features
        self.constants = world.observer.kernel_constants
        self.teams = world.team.astype(np.float32)
        self._arrays = {
            "unit_positions": ((n, 2), np.dtype(np.float32)),
            "unit_alive": ((n,), np.dtype(np.bool_)),
            "unit_health": ((n,), np.dtype(np.float32)),
            "unit_types": ((n,), np.dtype(np.uint8)),
            "unit_weapon_cooldowns": ((n,), np.dtype(np.float32)),
            "prev_movement_actions": ((n, 2), np.dtype(np.float32)),
            "prev_attack_actions": ((n,), np.dtype(np.int32)),
            "prev_actions": ((n,), np.dtype(np.int32)),
        }
        unread = ("prev_movement_actions", "prev_attack_actions") if world.observer.raw_features else ("prev_actions",)
        self.fields = {name: spec for name, spec in self._arrays.items() if name not in unread}
        self.fields[TAKEN] = ((1,), np.dtype(np.uint8))
        self.rebuilds = {"obs": (world.num_allies, world.obs_dim), "state": (world.state_dim,)}
        self._taken = np.ones((0, 1), dtype=np.uint8)

    def snapshot(self, state: SMAXState) -> dict[str, np.ndarray]:
        """The snapshot ``{field: [B, *shape]}`` of a (canonical) state: views of its arrays
        (valid until the env writes the next step into them) plus the taken flags."""
        out = {name: getattr(state, name) for name in self.fields if name != TAKEN}
        if len(self._taken) != state.batch_size:  # kept: the runner copies it, every step
            self._taken = np.ones((state.batch_size, 1), dtype=np.uint8)
        out[TAKEN] = self._taken
        return out

    def rebuild(self, snapshot: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``{obs [M, n_allies, obs_dim], state [M, 12 N]}`` float32 of M snapshots."""
        count = snapshot[TAKEN].shape[0]
        obs = np.empty((count,) + self.rebuilds["obs"], dtype=np.float32)
        state = np.empty((count,) + self.rebuilds["state"], dtype=np.float32)
        slots, hidden, obs_table, inv_last_action, map_size, max_health, raw_features = self.constants
        units = [np.ascontiguousarray(snapshot[name], dtype=dtype) if name in self.fields
                 else np.zeros((count,) + shape, dtype=dtype) for name, (shape, dtype) in self._arrays.items()]
        taken = np.ascontiguousarray(snapshot[TAKEN], dtype=np.uint8).reshape(count)
        rebuild_batch(*units, taken, slots, hidden, obs_table, inv_last_action, map_size, max_health, raw_features,
                      self.teams, self.num_allies, obs, state)
        return {"obs": obs, "state": state}

    def __repr__(self) -> str:
        return f"SMAXRebuilder({self.map_name}: {len(self.teams)} units, rebuilds obs and state)"
