"""The compiled rebuild of SMAX observations and world states from stored per-unit snapshots.

The replay buffer's ``buffer_obs_dtype: units`` keeps, per time slot, the unit arrays the
observations are a function of, and calls ``rebuild_batch`` on every slot of a sampled batch.
It runs the env's own per-env kernels (``observe_env`` for the allies, ``world_state_env``), so
a rebuilt value is bit-identical to the one the env returned for the same unit arrays.
"""
from __future__ import annotations

import numpy as np

from envs.smax.jit import kernel
from envs.smax.observation_kernels import N_MOVE_ACTIONS, observe_env, world_state_env

_ZERO = np.float32(0.0)


@kernel
def rebuild_batch(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, taken, slots,
                  hidden, obs_table, inv_last_action, map_size, max_health, raw_features, teams, num_allies, obs,
                  state):
    """The allies' observations and the world state of M snapshots, written into ``obs`` and ``state``.

    positions [M, N, 2], health [M, N], cooldowns [M, N], prev_moves [M, N, 2] float32; alive
    [M, N] bool; types [M, N] uint8; prev_attacks [M, N], prev_actions [M, N] int32 (the
    observation reads the first two, or with raw_features the third); taken [M] uint8 (0: a slot
    no snapshot was written to: its obs and state stay zero, as stored ones are); the observer's
    constants as in ``observe_batch`` plus max_health [6] float32 and teams [N] float32 (the
    unit teams, the same in every episode of a map). obs: [M, n_allies, F (N-1) + 10] float32
    (F = 13, or 11 with raw_features), state: [M, 12 N] float32.
    """
    count, n = alive.shape
    num_enemies = n - num_allies
    # the avail masks observe_env writes beside the observations: not kept
    avail_allies = np.empty((num_allies, N_MOVE_ACTIONS + num_enemies), dtype=np.uint8)
    avail_enemies = np.empty((num_enemies, N_MOVE_ACTIONS + num_allies), dtype=np.uint8)
    for m in range(count):
        if not taken[m]:
            obs[m] = _ZERO
            state[m] = _ZERO
            continue
        observe_env(positions[m], alive[m], health[m], types[m], cooldowns[m], prev_moves[m], prev_attacks[m],
                    prev_actions[m], slots, hidden, obs_table, inv_last_action, map_size, raw_features, num_allies,
                    obs[m], avail_allies, avail_enemies)
        world_state_env(positions[m], alive[m], health[m], types[m], cooldowns[m], teams, max_health, state[m])
