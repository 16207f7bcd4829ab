"""Compiled SMAX observers: unit_list observations with the avail masks, and the world state.

One loop over the observers of each env and over their slots, in float32 like JaxMARL. The
observations are jaxmarl 0.2.0's (13 features per other unit, normalised) or, with
``raw_features``, jaxmarl 0.0.2's (11 features per other unit: the raw last action and raw
cooldowns); the avail masks and the world state are the same in both releases. The
per-type constants come as ``obs_table`` (``[6, 5]`` float32, one row per unit type, columns
INV_HEALTH, INV_COOLDOWN, SIGHT, INV_SIGHT, ATTACK_RANGE: 1 / max health, 1 / base cooldown,
sight range, 1 / sight range, attack range).
"""
from __future__ import annotations

import numpy as np

from envs.smax.jit import kernel

INV_HEALTH, INV_COOLDOWN, SIGHT, INV_SIGHT, ATTACK_RANGE = range(5)
N_UNIT_FEATURES = 13  # health, rel x, rel y, last move x, last move y, last_targeted, cooldown, type one-hot (6)
N_UNIT_FEATURES_002 = 11  # jaxmarl 0.0.2: health, rel x, rel y, raw last action, raw cooldown, type one-hot (6)
N_OWN_FEATURES = 10  # health, x, y, cooldown, type one-hot (6)
N_STATE_FEATURES = 10  # per unit in the world state: health, raw x, raw y, raw cooldown, type one-hot (6)
N_MOVE_ACTIONS = 5  # north, east, south, west, stop
_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)


@kernel
def observe_batch(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, slots,
                  hidden, obs_table, inv_last_action, map_size, raw_features, num_allies):
    """unit_list observations of all N units and both teams' avail masks, for every env.

    positions [B, N, 2], health [B, N], cooldowns [B, N], prev_moves [B, N, 2] float32;
    alive [B, N] bool; types [B, N] uint8; prev_attacks [B, N], prev_actions [B, N] int32;
    slots [N, N-1] int64 (the unit in each observation slot of each unit); hidden [N, N-1] bool
    (slots whose last actions are hidden); inv_last_action [N] float32 (1 / (the unit's action
    count - 1)); map_size [2]; raw_features: jaxmarl 0.0.2's observation (``observe_env``).

    Returns ``(obs [B, N, F (N-1) + 10] float32 (F = 13, or 11 with raw_features), avail_allies
    [B, n_allies, 5 + n_enemies] uint8, avail_enemies [B, n_enemies, 5 + n_allies] uint8)``. A
    slot holds a unit only when both are alive and it is strictly inside the observer's sight
    range; attack slot k is the observer's opposing-team slot k, available when both are alive
    and the unit is strictly inside the observer's attack range.
    """
    batch, n = alive.shape
    num_enemies = n - num_allies
    stride = N_UNIT_FEATURES_002 if raw_features else N_UNIT_FEATURES
    obs = np.empty((batch, n, stride * (n - 1) + N_OWN_FEATURES), dtype=np.float32)
    avail_allies = np.empty((batch, num_allies, N_MOVE_ACTIONS + num_enemies), dtype=np.uint8)
    avail_enemies = np.empty((batch, num_enemies, N_MOVE_ACTIONS + num_allies), dtype=np.uint8)
    for b in range(batch):
        observe_env(positions[b], alive[b], health[b], types[b], cooldowns[b], prev_moves[b], prev_attacks[b],
                    prev_actions[b], slots, hidden, obs_table, inv_last_action, map_size, raw_features, num_allies,
                    obs[b], avail_allies[b], avail_enemies[b])
    return obs, avail_allies, avail_enemies


@kernel(inline=True)
def observe_env(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, slots, hidden,
                obs_table, inv_last_action, map_size, raw_features, num_allies, obs, avail_allies, avail_enemies):
    """``observe_batch`` of one env (its rows of the state), written into ``obs [M, obs_dim]``,
    ``avail_allies [n_allies, 5 + n_enemies]`` and ``avail_enemies [n_enemies, 5 + n_allies]``:
    the observations and masks of the first M units (M = N in the env; the replay buffer's
    rebuild, ``snapshot_kernels``, asks for the allies alone and discards the masks).

    jaxmarl 0.2.0 slot: health, rel x, rel y, last move x, y, last attack index / (actions - 1),
    cooldown / base clipped to [0, 1], type one-hot; own: health, x / W, y / H, clipped
    cooldown, type one-hot. ``raw_features`` (0.0.2) slot: health, rel x, rel y, the raw last
    action index (prev_actions), the raw cooldown in seconds, type one-hot; own: the same with
    the raw cooldown.
    """
    if raw_features:  # the flag as a constant: each call inlines its own copy of the loops
        _observe_env(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, slots,
                     hidden, obs_table, inv_last_action, map_size, True, num_allies, obs, avail_allies, avail_enemies)
    else:
        _observe_env(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, slots,
                     hidden, obs_table, inv_last_action, map_size, False, num_allies, obs, avail_allies,
                     avail_enemies)


@kernel(inline=True)
def _observe_env(positions, alive, health, types, cooldowns, prev_moves, prev_attacks, prev_actions, slots, hidden,
                 obs_table, inv_last_action, map_size, raw_features, num_allies, obs, avail_allies, avail_enemies):
    """``observe_env``'s loops, inlined into it once per value of ``raw_features``."""
    n = alive.shape[0]
    num_enemies = n - num_allies
    stride = N_UNIT_FEATURES_002 if raw_features else N_UNIT_FEATURES
    own_at = stride * (n - 1)
    obs[:] = _ZERO
    avail_allies[:] = 0
    avail_enemies[:] = 0
    for i in range(obs.shape[0]):
        ally = i < num_allies
        avail = avail_allies[i] if ally else avail_enemies[i - num_allies]
        first_opponent = num_allies - 1 if ally else num_enemies - 1
        avail[4] = 1
        if not alive[i]:
            continue
        for a in range(4):
            avail[a] = 1
        me = types[i]
        row = obs[i]
        for k in range(n - 1):
            j = slots[i, k]
            if not alive[j]:
                continue
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            dist = np.sqrt(dx * dx + dy * dy)
            if k >= first_opponent and dist < obs_table[me, ATTACK_RANGE]:
                avail[N_MOVE_ACTIONS + k - first_opponent] = 1
            if not dist < obs_table[me, SIGHT]:
                continue
            other = types[j]
            at = stride * k
            row[at] = health[j] * obs_table[other, INV_HEALTH]
            row[at + 1] = dx * obs_table[me, INV_SIGHT]
            row[at + 2] = dy * obs_table[me, INV_SIGHT]
            if raw_features:
                if not hidden[i, k]:
                    row[at + 3] = np.float32(prev_actions[j])
                row[at + 4] = cooldowns[j]
                row[at + 5 + other] = _ONE
                continue
            if not hidden[i, k]:
                row[at + 3] = prev_moves[j, 0]
                row[at + 4] = prev_moves[j, 1]
                row[at + 5] = np.float32(prev_attacks[j]) * inv_last_action[j]
            row[at + 6] = _clipped_cooldown(cooldowns[j], obs_table[other, INV_COOLDOWN])
            row[at + 7 + other] = _ONE
        row[own_at] = health[i] * obs_table[me, INV_HEALTH]
        row[own_at + 1] = positions[i, 0] / map_size[0]
        row[own_at + 2] = positions[i, 1] / map_size[1]
        if raw_features:
            row[own_at + 3] = cooldowns[i]
        else:
            row[own_at + 3] = _clipped_cooldown(cooldowns[i], obs_table[me, INV_COOLDOWN])
        row[own_at + 4 + me] = _ONE


@kernel
def _clipped_cooldown(cooldown, inv_base):
    """The cooldown feature: cooldown / base cooldown, clipped to [0, 1]."""
    return min(max(cooldown * inv_base, _ZERO), _ONE)


@kernel
def world_state_batch(positions, alive, health, types, cooldowns, teams, max_health):
    """Global state ``[B, 12 N]`` float32: per unit (zeros if dead) health / max, raw x, raw y,
    raw cooldown (seconds, unclipped), type one-hot; then the N teams; then the N type codes.

    positions [B, N, 2], health, cooldowns, teams [B, N] float32; alive [B, N] bool; types
    [B, N] uint8; max_health [6] float32.
    """
    batch, n = alive.shape
    out = np.empty((batch, (N_STATE_FEATURES + 2) * n), dtype=np.float32)
    for b in range(batch):
        world_state_env(positions[b], alive[b], health[b], types[b], cooldowns[b], teams[b], max_health, out[b])
    return out


@kernel(inline=True)
def world_state_env(positions, alive, health, types, cooldowns, teams, max_health, out):
    """``world_state_batch`` of one env (its rows of the state), written into ``out [12 N]``."""
    n = alive.shape[0]
    out[:] = _ZERO
    for i in range(n):
        kind = types[i]
        out[N_STATE_FEATURES * n + i] = teams[i]
        out[(N_STATE_FEATURES + 1) * n + i] = kind
        if not alive[i]:
            continue
        at = N_STATE_FEATURES * i
        out[at] = health[i] / max_health[kind]
        out[at + 1] = positions[i, 0]
        out[at + 2] = positions[i, 1]
        out[at + 3] = cooldowns[i]
        out[at + 4 + kind] = _ONE


@kernel
def first_unavailable(actions, avail, active):
    """Flat index ``b * n + i`` of the first action of an active env that is out of range or
    unavailable, or -1 when all are valid.

    actions [B, n] int64; avail [B, n, A] uint8; active [B] bool.
    """
    batch, n = actions.shape
    for b in range(batch):
        if not active[b]:
            continue
        for i in range(n):
            action = actions[b, i]
            if action < 0 or action >= avail.shape[2] or avail[b, i, action] == 0:
                return b * n + i
    return -1
