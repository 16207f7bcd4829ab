"""A literal numpy statement of one SMAX env step (spec sections 3.3-3.6 and 6), the tests' oracle.

Vectorised over envs and units, written from the spec and not from the compiled kernels: all
units at once, every substep in full. The float32 operations are the kernels' and every sum
over units runs in float64 in increasing unit order (``np.cumsum``), so the two agree bit for bit.
A world with ``jaxmarl_version="0.0.2"`` follows jaxmarl 0.0.2's rules, read from its
``smax_env.py``: every unit whose action is a move or stop moves and is clipped (dead or alive),
an attacker's position is left as it is, every pair pushes, and observations carry 11 raw
features per other unit (docs/smax.md).
"""
from __future__ import annotations

import numpy as np

from envs.smax import SMAXState, SMAXWorld

F32 = np.float32


def reference_push(pos: np.ndarray, alive: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """One push pass: pos [B, N, 2], alive [B, N] (the units that push and are pushed),
    radius [B, N] -> new positions."""
    delta = pos[:, :, None, :] - pos[:, None, :, :]  # p_i - p_j
    dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
    reach = radius[:, :, None] + radius[:, None, :]
    overlap = np.maximum(reach / (dist + F32(1e-6)) - F32(1.0), F32(0.0))
    pairs = alive[:, :, None] & alive[:, None, :] & ~np.eye(pos.shape[1], dtype=bool)
    terms = delta * np.where(pairs, overlap, F32(0.0))[..., None]
    shift = np.cumsum(terms.astype(np.float64), axis=2)[:, :, -1]
    return pos + (shift * 0.5).astype(F32)


def reference_step(world: SMAXWorld, state: SMAXState, actions: np.ndarray,
                   jitter: np.ndarray) -> tuple[SMAXState, np.ndarray]:
    """``(next state, rewards [B, 2])`` of ``actions [B, N]`` with cooldown draws ``jitter [B, S, N]``."""
    batch, n = state.unit_alive.shape
    na = world.num_allies
    table = world.unit_type_velocities * F32(world.time_per_step)
    speed = table[state.unit_types]
    attack_range = world.unit_type_attack_ranges[state.unit_types]
    damage = world.unit_type_attacks[state.unit_types]
    base_cooldown = world.unit_type_weapon_cooldowns[state.unit_types]
    radius = world.unit_type_radiuses[state.unit_types]
    max_health = world.unit_type_health[state.unit_types]
    moves = world._moves[actions]
    target = world.attack_targets[np.arange(n), actions]
    dt, three_dt = F32(world.time_per_step), F32(3 * world.time_per_step)
    size = np.asarray([world.map_width, world.map_height], dtype=F32)
    envs = np.arange(batch)

    pos, health = state.unit_positions.copy(), state.unit_health.copy()
    cooldown, alive = state.unit_weapon_cooldowns.copy(), state.unit_alive.copy()
    for s in range(world.world_steps_per_env_step):
        # attacks: range, aliveness and cooldown at the start of the substep
        to_target = np.take_along_axis(pos, target[..., None], axis=1) - pos
        dist = np.sqrt(to_target[..., 0] * to_target[..., 0] + to_target[..., 1] * to_target[..., 1])
        fires = ((actions >= 5) & alive & np.take_along_axis(alive, target, axis=1)
                 & (cooldown <= 0) & (dist < attack_range))
        hits = np.zeros((batch, n))
        for i in range(n):  # scatter-add in attacker order
            hits[envs, target[:, i]] += np.where(fires[:, i], damage[:, i], 0.0)
        health = np.where(hits != 0, np.maximum(health - hits.astype(F32), F32(0.0)), health)
        cooldown = np.where(fires, base_cooldown + (jitter[:, s] * three_dt - dt), cooldown - dt)
        if world.jaxmarl_002:
            # 0.0.2: moves and stops of every unit, clipped; attackers stay where they are
            moved = np.minimum(np.maximum(pos + moves * speed[..., None], F32(0.0)), size)
            pos = np.where((actions < 5)[..., None], moved, pos)
        else:
            # movement of alive units, clipped
            pos = np.where(alive[..., None], pos + moves * speed[..., None], pos)
            pos = np.minimum(np.maximum(pos, F32(0.0)), size)
        # walls, deaths, push
        if world.walls_cause_death:
            health = np.where(((pos <= 0) | (pos >= size)).any(axis=-1), F32(0.0), health)
        alive = health > 0
        pos = reference_push(pos, np.ones_like(alive) if world.jaxmarl_002 else alive, radius)

    lost = ((health - state.unit_health) / max_health).astype(np.float64)
    allies_dead, enemies_dead = ~alive[:, :na].any(axis=1), ~alive[:, na:].any(axis=1)
    ally_won, enemy_won = enemies_dead & ~allies_dead, allies_dead & ~enemies_dead
    bonus = F32(world.won_battle_bonus)
    if world.use_self_play_reward:
        outcome = ally_won.astype(F32) - enemy_won.astype(F32)
        rewards = np.stack([outcome * bonus, -outcome * bonus], axis=1)
    else:
        rewards = np.stack([(np.abs(np.cumsum(lost[:, na:], axis=1)[:, -1]) / (n - na)).astype(F32),
                            (np.abs(np.cumsum(lost[:, :na], axis=1)[:, -1]) / na).astype(F32)], axis=1)
        rewards[:, 0] += np.where(ally_won, bonus, F32(0.0))
        rewards[:, 1] += np.where(enemy_won, bonus, F32(0.0))
    attacks = np.where(actions >= 5, actions, 0).astype(np.int32)
    nxt = SMAXState(pos, alive, state.unit_teams, health, state.unit_types, cooldown, moves, attacks,
                    actions.astype(np.int32), state.step + 1,
                    allies_dead | enemies_dead | (state.step >= world.max_steps))
    nxt.restore(state.done, state)
    rewards[state.done] = 0.0
    return nxt, rewards


def reference_obs(world: SMAXWorld, state: SMAXState) -> np.ndarray:
    """unit_list observations ``[B, N, obs_dim]`` of every unit (spec section 5.1; 11 raw
    features per other unit for ``jaxmarl_version="0.0.2"``)."""
    types, pos, alive = state.unit_types, state.unit_positions, state.unit_alive
    batch, n = alive.shape
    one = F32(1.0)
    slots = world.observer.slots  # [N, N-1]
    observer = np.arange(n)[:, None]
    delta = pos[:, slots] - pos[:, observer]  # [B, N, N-1, 2]
    dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
    sight = world.unit_type_sight_ranges[types]
    visible = alive[:, observer] & alive[:, slots] & (dist < sight[:, :, None])
    inv_health = (one / world.unit_type_health)[types]
    inv_cooldown = (one / world.unit_type_weapon_cooldowns)[types]
    cooldown = np.clip(state.unit_weapon_cooldowns * inv_cooldown, F32(0.0), one)
    one_hot = np.eye(6, dtype=F32)[types]
    hidden = ~world.see_enemy_actions & (world.team[slots] != world.team[:, None])
    inv_last_action = (1.0 / (world.num_actions_per_unit - 1)).astype(F32)

    if world.jaxmarl_002:
        seen = np.zeros((batch, n, n - 1, 11), dtype=F32)
        seen[..., 3] = np.where(hidden, F32(0.0), state.prev_actions.astype(F32)[:, slots])
        cooldown = state.unit_weapon_cooldowns  # raw seconds, in the slots and the own features
        seen[..., 4] = cooldown[:, slots]
        seen[..., 5:] = one_hot[:, slots]
    else:
        seen = np.zeros((batch, n, n - 1, 13), dtype=F32)
        seen[..., 3:5] = np.where(hidden[..., None], F32(0.0), state.prev_movement_actions[:, slots])
        seen[..., 5] = np.where(hidden, F32(0.0), (state.prev_attack_actions.astype(F32) * inv_last_action)[:, slots])
        seen[..., 6] = cooldown[:, slots]
        seen[..., 7:] = one_hot[:, slots]
    seen[..., 0] = (state.unit_health * inv_health)[:, slots]
    seen[..., 1:3] = delta * (one / sight)[:, :, None, None]
    seen *= visible[..., None]
    own = np.concatenate([(state.unit_health * inv_health)[..., None], pos / np.asarray(
        [world.map_width, world.map_height], dtype=F32), cooldown[..., None], one_hot], axis=-1) * alive[..., None]
    return np.concatenate([seen.reshape(batch, n, -1), own], axis=-1)


def reference_avail(world: SMAXWorld, state: SMAXState) -> tuple[np.ndarray, np.ndarray]:
    """``(allies [B, n_allies, 5 + n_enemies], enemies [B, n_enemies, 5 + n_allies])`` uint8
    (spec section 4.2); enemy attack slot k is ally n_allies - 1 - k."""
    na = world.num_allies
    pos, alive = state.unit_positions, state.unit_alive
    delta = pos[:, :na, None, :] - pos[:, None, na:, :]
    dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])  # [B, na, ne]
    attack_range = world.unit_type_attack_ranges[state.unit_types]
    both = alive[:, :na, None] & alive[:, None, na:]
    ally_hits = both & (dist < attack_range[:, :na, None])
    enemy_hits = (both & (dist < attack_range[:, None, na:])).transpose(0, 2, 1)[:, :, ::-1]

    def mask(unit_alive: np.ndarray, hits: np.ndarray) -> np.ndarray:
        moves = np.repeat(unit_alive[..., None], 4, axis=-1)
        stop = np.ones(unit_alive.shape + (1,), dtype=bool)
        return np.concatenate([moves, stop, hits], axis=-1).astype(np.uint8)

    return mask(alive[:, :na], ally_hits), mask(alive[:, na:], enemy_hits)
