"""The compiled step of ``SMAXEnv``: heuristic enemies, world step and observers of every env in one call.

It only orders the per-env kernels of ``heuristic_kernel``, ``world_kernels`` and
``observation_kernels`` (the rules live there), so that a training step costs one dispatch and
writes into buffers the env owns instead of returning fresh arrays.
"""
from __future__ import annotations

import numpy as np

from envs.smax.heuristic_kernel import heuristic_env, heuristic_scratch
from envs.smax.jit import kernel
from envs.smax.observation_kernels import observe_env, world_state_env
from envs.smax.world_kernels import step_env, step_scratch

STOP = 4  # the action of the allies of an env that is done


@kernel
def env_step_batch(state, obs, ally_actions, default_target, last_attacked, uniforms, out_state, rewards, out_obs,
                   out_avail_allies, out_avail_enemies, out_world_state, out_default, out_last, world, heuristic,
                   observer):
    """One ``SMAXEnv`` step of every env, written into the ``out_*`` buffers.

    state / out_state: tuples (positions [B, N, 2], alive, health, cooldowns, types, teams,
    prev_moves [B, N, 2], prev_attacks, prev_actions, step [B], done [B]) with the dtypes of ``SMAXState``
    (out_state's types and teams are not written); obs: [B, N, obs_dim] the observations of
    ``state``; ally_actions: [B, n_allies] int64, valid for envs not done (the others stop);
    default_target [B, n_enemies, 2], last_attacked [B, n_enemies]: the heuristic's state;
    uniforms: [B, 2 n_enemies n_allies + S N] U[0, 1) draws, the heuristic's block
    [2, n_enemies, n_allies] then the cooldown jitter [S, N] of each env.
    world: (attack_targets, moves, type_table, params, num_allies, max_steps, walls_cause_death,
    self_play, dead_units_act); heuristic: (first_slot, stride, sight, attack_range, map_size,
    diagonal, random_attack, shoot); observer: (slots, hidden, obs_table, inv_last_action,
    map_size, max_health, raw_features). The two flags (jaxmarl 0.0.2's rules) are the same for
    every env of a world: ``step_env`` and ``observe_env`` pick the copy of their loops compiled
    for the flag's value, once per env.

    Writes the next state, rewards [B, 2], the next observations and avail masks, the world
    state [B, 12 N] and the heuristic's next state. An env already done keeps its state, gets
    reward 0, and (like ``HeuristicEnemySMAX``) its enemies still act on their observations.
    """
    positions, alive, health, cooldowns, types, teams, prev_moves, prev_attacks, prev_actions, step, done = state
    o_pos, o_alive, o_health, o_cooldown, _, _, o_moves, o_attacks, o_actions, o_step, o_done = out_state
    (attack_targets, moves, type_table, params, num_allies, max_steps, walls_cause_death, self_play,
     dead_units_act) = world
    first_slot, stride, sight, attack_range, map_size, diagonal, random_attack, shoot = heuristic
    slots, hidden, obs_table, inv_last_action, obs_map_size, max_health, raw_features = observer
    batch, n = alive.shape
    num_enemies = n - num_allies
    drawn = 2 * num_enemies * num_allies
    heuristic_uniforms = np.empty((2, num_enemies, num_allies), dtype=np.float32)
    jitter = np.empty(((uniforms.shape[1] - drawn) // n, n), dtype=np.float32)
    # flat views of the two blocks, filled from each env's row of uniforms
    heuristic_flat, jitter_flat = heuristic_uniforms.reshape(drawn), jitter.reshape(jitter.size)
    joint = np.empty(n, dtype=np.int64)
    world_scratch = step_scratch(n)
    enemy_scratch = heuristic_scratch(num_allies)
    # the next state starts as this one (done envs keep it): whole-batch copies
    o_pos[:] = positions
    o_alive[:] = alive
    o_health[:] = health
    o_cooldown[:] = cooldowns
    o_moves[:] = prev_moves
    o_attacks[:] = prev_attacks
    o_actions[:] = prev_actions
    o_step[:] = step
    o_done[:] = done
    rewards[:] = 0.0
    for b in range(batch):
        heuristic_flat[:] = uniforms[b, :drawn]
        jitter_flat[:] = uniforms[b, drawn:]
        heuristic_env(obs[b, num_allies:], default_target[b], last_attacked[b], heuristic_uniforms, num_allies,
                      first_slot, stride, sight, attack_range, map_size, diagonal, random_attack, shoot,
                      joint[num_allies:], out_default[b], out_last[b], enemy_scratch)
        for i in range(num_allies):
            joint[i] = STOP if done[b] else ally_actions[b, i]
        if not done[b]:
            o_done[b] = step_env(o_pos[b], o_alive[b], o_health[b], o_cooldown[b], types[b], o_moves[b],
                                 o_attacks[b], o_actions[b], health[b], step[b], joint, jitter, attack_targets,
                                 moves, type_table, params, num_allies, max_steps, walls_cause_death, self_play,
                                 dead_units_act, rewards[b], world_scratch)
            o_step[b] = step[b] + 1
        observe_env(o_pos[b], o_alive[b], o_health[b], types[b], o_cooldown[b], o_moves[b], o_attacks[b],
                    o_actions[b], slots, hidden, obs_table, inv_last_action, obs_map_size, raw_features, num_allies,
                    out_obs[b], out_avail_allies[b], out_avail_enemies[b])
        world_state_env(o_pos[b], o_alive[b], o_health[b], types[b], o_cooldown[b], teams[b], max_health,
                        out_world_state[b])
