"""Compiled SMAX world rules: one env step of 8 substeps, and the push pass.

jaxmarl 0.2.0 by default; with ``dead_units_act`` (``jaxmarl_version="0.0.2"``) the rules of
jaxmarl 0.0.2, from before JaxMARL commit d0c5a42: dead units keep carrying out their move and
stop actions and take part in the push, and a unit that attacks keeps its position unclipped.

Plain loops over the units of each env, in float32 like JaxMARL; sums over units (damage on a
target, the push on a unit, the reward) run in float64 in increasing unit order, so a result
does not depend on the batch, the CPU's vector width or the order of the envs.

Per-type constants come as ``type_table`` (``[6, 6]`` float32, one row per unit type, columns
SPEED (velocity times dt: the distance of one substep), ATTACK_RANGE, DAMAGE, COOLDOWN, RADIUS,
HEALTH), the scalars as ``params`` (float32: DT, THREE_DT, WIDTH, HEIGHT, BONUS).
"""
from __future__ import annotations

import numpy as np

from envs.smax.jit import kernel

# columns of the per-type table
SPEED, ATTACK_RANGE, DAMAGE, COOLDOWN, RADIUS, HEALTH = range(6)
# entries of PARAMS
DT, THREE_DT, WIDTH, HEIGHT, BONUS = range(5)
N_MOVE_ACTIONS = 5
_EPS = np.float32(1e-6)
_ONE = np.float32(1.0)
_ZERO = np.float32(0.0)
_HALF = 0.5
# pairs farther apart than sqrt(1.001) (r_i + r_j) have overlap exactly 0 in float32: skipping
# them (no sqrt, no division) leaves every sum unchanged
_FAR = np.float32(1.001)


@kernel
def push_units(positions, alive, radius, shift):
    """One simultaneous push pass of one env, in place (firmness 1, no clipping).

    positions: [N, 2] float32; alive: [N] bool; radius: [N] float32; shift: [N, 2] float64
    scratch. Each alive unit moves by 1/2 sum_j (p_i - p_j) max(0, (r_i + r_j) / (d_ij + 1e-6) - 1)
    over the other alive units j; dead units neither push nor are pushed.
    """
    n = positions.shape[0]
    for i in range(n):
        sx = 0.0
        sy = 0.0
        if alive[i]:
            for j in range(n):
                if j == i or not alive[j]:
                    continue
                dx = positions[i, 0] - positions[j, 0]
                dy = positions[i, 1] - positions[j, 1]
                reach = radius[i] + radius[j]
                d2 = dx * dx + dy * dy
                if d2 >= reach * reach * _FAR:
                    continue
                overlap = reach / (np.sqrt(d2) + _EPS) - _ONE
                if overlap > _ZERO:
                    sx += dx * overlap
                    sy += dy * overlap
        shift[i, 0] = sx
        shift[i, 1] = sy
    for i in range(n):
        positions[i, 0] += np.float32(shift[i, 0] * _HALF)
        positions[i, 1] += np.float32(shift[i, 1] * _HALF)


@kernel
def push_batch(positions, alive, types, type_table):
    """``push_units`` of every env, in place: positions [B, N, 2], alive [B, N], types [B, N]."""
    batch, n = alive.shape
    radius = np.empty(n, dtype=np.float32)
    shift = np.empty((n, 2), dtype=np.float64)
    for b in range(batch):
        for i in range(n):
            radius[i] = type_table[types[b, i], RADIUS]
        push_units(positions[b], alive[b], radius, shift)


@kernel
def step_batch(positions, alive, health, cooldowns, types, prev_moves, prev_attacks, prev_actions, step, done,
               actions, jitter, attack_targets, moves, type_table, params, num_allies, max_steps,
               walls_cause_death, self_play, dead_units_act):
    """One env step of every env of the batch.

    positions [B, N, 2], health [B, N], cooldowns [B, N] float32; alive [B, N] bool; types
    [B, N] uint8; prev_moves [B, N, 2] float32, prev_attacks [B, N], prev_actions [B, N] int32
    (the last actions, kept for envs already done); step [B] int32; done [B] bool; actions
    [B, N] int64 (valid, each unit's own indexing); jitter [B, S, N] float32 U[0, 1) (one per
    unit and substep); attack_targets [N, A] int64 (the unit each action attacks, the unit itself
    for non-attacks); moves [A, 2] float32 (movement vector of each action); dead_units_act:
    jaxmarl 0.0.2's rules for dead units (see the module doc).

    Returns fresh ``(positions, alive, health, cooldowns, prev_moves [B, N, 2] float32,
    prev_attacks [B, N] int32, prev_actions [B, N] int32, step, done, rewards [B, 2] float32)``.
    Envs already done come back unchanged with reward 0.
    """
    batch, n = alive.shape
    out_pos = positions.copy()
    out_alive = alive.copy()
    out_health = health.copy()
    out_cooldown = cooldowns.copy()
    out_moves = prev_moves.copy()
    out_attacks = prev_attacks.copy()
    out_actions = prev_actions.copy()
    out_step = step.copy()
    out_done = done.copy()
    rewards = np.zeros((batch, 2), dtype=np.float32)
    scratch = step_scratch(n)
    for b in range(batch):
        if not done[b]:
            out_done[b] = step_env(out_pos[b], out_alive[b], out_health[b], out_cooldown[b], types[b], out_moves[b],
                                   out_attacks[b], out_actions[b], health[b], step[b], actions[b], jitter[b],
                                   attack_targets, moves, type_table, params, num_allies, max_steps,
                                   walls_cause_death, self_play, dead_units_act, rewards[b], scratch)
            out_step[b] = step[b] + 1
    return (out_pos, out_alive, out_health, out_cooldown, out_moves, out_attacks, out_actions, out_step, out_done,
            rewards)


@kernel
def step_scratch(n):
    """Work arrays of ``step_env`` for N units: (hits [N] float64, shift [N, 2] float64, target
    [N] int64, radius [N] float32, everyone [N] bool all True: the units that push when dead
    units take part)."""
    return (np.empty(n, dtype=np.float64), np.empty((n, 2), dtype=np.float64), np.empty(n, dtype=np.int64),
            np.empty(n, dtype=np.float32), np.ones(n, dtype=np.bool_))


@kernel(inline=True)
def step_env(pos, alive, health, cooldown, types, prev_moves, prev_attacks, prev_actions, before, step, actions,
             jitter, attack_targets, moves, type_table, params, num_allies, max_steps, walls_cause_death,
             self_play, dead_units_act, rewards, scratch):
    """One env step of one env that is not done, in place on its rows (pos [N, 2], alive,
    health, cooldown, types, prev_moves [N, 2], prev_attacks [N], prev_actions [N], holding the
    state before the step); before: [N] the health before the step; step: the step count before
    it; actions [N]; jitter [S, N]; rewards: [2] written. Returns whether the env is done after it.
    """
    hits, shift, target, radius, everyone = scratch
    for i in range(pos.shape[0]):
        action = actions[i]
        prev_moves[i, 0] = moves[action, 0]
        prev_moves[i, 1] = moves[action, 1]
        prev_attacks[i] = action if action >= N_MOVE_ACTIONS else 0
        prev_actions[i] = action
        target[i] = attack_targets[i, action]
        radius[i] = type_table[types[i], RADIUS]
    if dead_units_act:  # the flag as a constant: each call inlines its own copy of the substep loops
        _substeps(pos, alive, health, cooldown, types, prev_moves, target, radius, jitter, type_table, params,
                  walls_cause_death, True, everyone, hits, shift)
    else:
        _substeps(pos, alive, health, cooldown, types, prev_moves, target, radius, jitter, type_table, params,
                  walls_cause_death, False, everyone, hits, shift)
    allies_dead, enemies_dead = _reward(before, health, alive, types, type_table, params[BONUS], num_allies,
                                        self_play, rewards)
    return allies_dead or enemies_dead or step >= max_steps


@kernel(inline=True)
def _substeps(pos, alive, health, cooldown, types, move, target, radius, jitter, type_table, params,
              walls_cause_death, dead_units_act, everyone, hits, work):
    """The world substeps of one env, in place: attacks, cooldowns, movement, walls, deaths, push.

    move: [N, 2] the decoded movement vector of each unit; target: [N] the attacked unit (the
    unit itself for non-attacks); jitter: [S, N] the cooldown draws. jaxmarl 0.2.0: alive units
    move, every position is clipped to the map, alive units push. ``dead_units_act`` (0.0.2):
    every unit that moves or stops (dead or alive) moves and is clipped, an attacker keeps its
    position as it is, and every unit pushes (``everyone`` [N] all True).
    """
    n = pos.shape[0]
    dt, three_dt = params[DT], params[THREE_DT]
    width, height = params[WIDTH], params[HEIGHT]
    for s in range(jitter.shape[0]):
        # attacks and cooldowns read positions, aliveness and cooldowns at the start of the substep
        for i in range(n):
            hits[i] = 0.0
        for i in range(n):
            t = target[i]
            kind = types[i]
            fires = False
            if t != i and alive[i] and alive[t] and cooldown[i] <= _ZERO:
                dx = pos[t, 0] - pos[i, 0]
                dy = pos[t, 1] - pos[i, 1]
                fires = np.sqrt(dx * dx + dy * dy) < type_table[kind, ATTACK_RANGE]
            if fires:
                hits[t] += type_table[kind, DAMAGE]
                # base cooldown + U(-dt, 2 dt)
                cooldown[i] = type_table[kind, COOLDOWN] + (jitter[s, i] * three_dt - dt)
            else:
                cooldown[i] -= dt
        for i in range(n):
            if hits[i] != 0.0:
                health[i] = max(health[i] - np.float32(hits[i]), _ZERO)
            if dead_units_act:
                if target[i] == i:  # a move or stop, dead or alive; an attacker is not moved
                    speed = type_table[types[i], SPEED]
                    pos[i, 0] = min(max(pos[i, 0] + move[i, 0] * speed, _ZERO), width)
                    pos[i, 1] = min(max(pos[i, 1] + move[i, 1] * speed, _ZERO), height)
            else:
                if alive[i]:
                    speed = type_table[types[i], SPEED]
                    pos[i, 0] += move[i, 0] * speed
                    pos[i, 1] += move[i, 1] * speed
                pos[i, 0] = min(max(pos[i, 0], _ZERO), width)
                pos[i, 1] = min(max(pos[i, 1], _ZERO), height)
            if walls_cause_death and (pos[i, 0] <= _ZERO or pos[i, 0] >= width
                                      or pos[i, 1] <= _ZERO or pos[i, 1] >= height):
                health[i] = _ZERO
            alive[i] = health[i] > _ZERO
        if dead_units_act:
            push_units(pos, everyone, radius, work)
        else:
            push_units(pos, alive, radius, work)


@kernel
def _reward(before, after, alive, types, type_table, bonus, num_allies, self_play, out):
    """Write the (allies, enemies) reward of one env step into ``out [2]``; return the two
    wiped-out flags (allies dead, enemies dead).

    Damage reward: |sum over the opposing units of (after - before) / max health| / their
    count; the win bonus goes to a team whose opponents are all dead while it is not. With
    ``self_play`` only the outcome counts: +bonus for the winner, -bonus for the loser.
    """
    n = alive.shape[0]
    lost_allies = 0.0
    lost_enemies = 0.0
    allies_alive = False
    enemies_alive = False
    for i in range(n):
        lost = (after[i] - before[i]) / type_table[types[i], HEALTH]
        if i < num_allies:
            lost_allies += lost
            allies_alive = allies_alive or alive[i]
        else:
            lost_enemies += lost
            enemies_alive = enemies_alive or alive[i]
    ally_won = allies_alive and not enemies_alive
    enemy_won = enemies_alive and not allies_alive
    if self_play:
        outcome = np.float32(1.0) if ally_won else (np.float32(-1.0) if enemy_won else _ZERO)
        out[0] = outcome * bonus
        out[1] = -outcome * bonus
    else:
        out[0] = np.float32(abs(lost_enemies) / (n - num_allies))
        out[1] = np.float32(abs(lost_allies) / num_allies)
        if ally_won:
            out[0] += bonus
        if enemy_won:
            out[1] += bonus
    return not allies_alive, not enemies_alive
