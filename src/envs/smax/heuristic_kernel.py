"""The compiled SMAX heuristic (JaxMARL ``create_heuristic_policy``): one loop over the units of a team."""
from __future__ import annotations

import numpy as np

from envs.smax.jit import kernel
from envs.smax.observation_kernels import N_MOVE_ACTIONS, N_OWN_FEATURES

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)


@kernel
def heuristic_batch(obs, default_target, last_attacked, uniforms, num_opponents, first_slot, stride, sight,
                    attack_range, map_size, diagonal, random_attack, shoot):
    """Actions of every unit of one team from its unit_list observations.

    obs [B, n, obs_dim] float32; default_target [B, n, 2] float32 (0 before the first call);
    last_attacked [B, n] int64 (opposing slot, -1 for none); uniforms [B, 2, n, K] float32
    U[0, 1) (row 0 picks the chase target, row 1 the random-mode attack target); num_opponents:
    K; first_slot: the feature offset of the first opposing slot; stride: the features per slot (13 in
    jaxmarl 0.2.0's observation, 11 in 0.0.2's); sight, attack_range [6] float32 per type;
    map_size [2]; diagonal: the map diagonal (an unreachable distance).

    Returns ``(actions [B, n] int64, default_target, last_attacked)`` (fresh arrays).
    """
    batch, n, _ = obs.shape
    actions = np.empty((batch, n), dtype=np.int64)
    next_default = np.empty_like(default_target)
    next_last = np.empty((batch, n), dtype=np.int64)
    scratch = heuristic_scratch(num_opponents)
    for b in range(batch):
        heuristic_env(obs[b], default_target[b], last_attacked[b], uniforms[b], num_opponents, first_slot, stride,
                      sight, attack_range, map_size, diagonal, random_attack, shoot, actions[b], next_default[b],
                      next_last[b], scratch)
    return actions, next_default, next_last


@kernel
def heuristic_scratch(num_opponents):
    """Work arrays of ``heuristic_env``: (dist [K] float32, rel [K, 2] float32, shootable [K],
    visible [K] bool)."""
    return (np.empty(num_opponents, dtype=np.float32), np.empty((num_opponents, 2), dtype=np.float32),
            np.empty(num_opponents, dtype=np.bool_), np.empty(num_opponents, dtype=np.bool_))


@kernel(inline=True)
def heuristic_env(obs, default_target, last_attacked, uniforms, num_opponents, first_slot, stride, sight,
                  attack_range, map_size, diagonal, random_attack, shoot, actions, next_default, next_last, scratch):
    """``heuristic_batch`` of one env: obs [n, obs_dim], default_target [n, 2], last_attacked
    [n], uniforms [2, n, K]; writes actions [n], next_default [n, 2] and next_last [n]."""
    dist, rel, shootable, visible = scratch
    n, obs_dim = obs.shape
    own = obs_dim - N_OWN_FEATURES
    for i in range(n):
        row = obs[i]
        kind = _type_of(row, own)
        x = row[own + 1] * map_size[0]
        y = row[own + 2] * map_size[1]
        can_shoot = False
        can_see = False
        for k in range(num_opponents):
            at = first_slot + stride * k
            visible[k] = row[at] > _ZERO
            rel[k, 0] = row[at + 1] * sight[kind]
            rel[k, 1] = row[at + 2] * sight[kind]
            dist[k] = np.sqrt(rel[k, 0] * rel[k, 0] + rel[k, 1] * rel[k, 1])
            shootable[k] = visible[k] and dist[k] < attack_range[kind]
            can_shoot = can_shoot or shootable[k]
            can_see = can_see or visible[k]

        if random_attack:
            chosen = _pick_uniform(shootable, uniforms[1, i])
        else:  # the closest shootable unit (the first of equals), slot 0 when none
            chosen = 0
            best = diagonal
            for k in range(num_opponents):
                if shootable[k] and dist[k] < best:
                    best = dist[k]
                    chosen = k
        last = last_attacked[i]
        if last != -1 and shootable[last]:
            chosen = last  # the sticky target
        next_last[i] = chosen if shootable[chosen] else -1

        next_default[i, 0] = default_target[i, 0]
        next_default[i, 1] = default_target[i, 1]
        if last == -1 and default_target[i, 0] == _ZERO and default_target[i, 1] == _ZERO:
            # first call: the unit's position reflected through the map centre
            next_default[i, 0] = map_size[0] - x
            next_default[i, 1] = map_size[1] - y
        if can_see:  # towards a visible opposing unit drawn uniformly
            chase = _pick_uniform(visible, uniforms[0, i])
            dx = (x + rel[chase, 0]) - x
            dy = (y + rel[chase, 1]) - y
        else:
            dx = next_default[i, 0] - x
            dy = next_default[i, 1] - y
        actions[i] = chosen + N_MOVE_ACTIONS if shoot and can_shoot else _move_towards(dx, dy)


@kernel
def _type_of(row, own):
    """The unit type code from the own-features one-hot (a dead unit's zeros read as marine)."""
    kind = 0
    for t in range(1, 6):
        if row[own + 4 + t] > row[own + 4 + kind]:
            kind = t
    return kind


@kernel
def _pick_uniform(mask, u):
    """A uniformly chosen True entry of ``mask [K]`` given iid ``u [K]`` U[0, 1): the True entry
    with the largest draw (the first of equals; 0 where no entry is True)."""
    chosen = 0
    best = _ZERO
    for k in range(mask.shape[0]):
        score = u[k] + _ONE if mask[k] else _ZERO  # u + 1 > 0 even where u is 0
        if score > best:
            best = score
            chosen = k
    return chosen


@kernel
def _move_towards(dx, dy):
    """The move (0 N, 1 E, 2 S, 3 W) with the largest dot product with (dx, dy), ties in that order."""
    move = 0
    best = dy
    if dx > best:
        move, best = 1, dx
    if -dy > best:
        move, best = 2, -dy
    if -dx > best:
        move = 3
    return move
