"""SMAXWorld: a pure, batched numpy port of JaxMARL's two-team SMAX (jaxmarl 0.2.0 semantics)."""
from __future__ import annotations

from dataclasses import fields

import numpy as np

from envs.smax.observations import N_MOVE_ACTIONS, Observer
from envs.smax.scenarios import Scenario, map_name_to_scenario, stats_array
from envs.smax.spawn import reset_layout
from envs.smax.state import SMAXState
from envs.smax.streams import RNG, uniform

# Above this many units the push sums the few overlapping pairs sparsely instead of densely.
_DENSE_PUSH_MAX_UNITS = 16
try:  # the C function behind np.count_nonzero, without its Python wrapper
    from numpy._core._multiarray_umath import count_nonzero as _count_nonzero
except ImportError:  # pragma: no cover
    _count_nonzero = np.count_nonzero
# Batches of more than this many unit pairs (B N^2) are stepped in blocks of envs.
_PAIRS_PER_BLOCK = 1 << 17
# Discrete action -> movement vector; 4 (stop) and every attack action stand still.
_MOVES = np.asarray([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]], dtype=np.float32)


class _PushWork:
    """Views ``z_i [B, N, 1]``, ``z_j [B, 1, N]`` of the positions and ``[B, N, N]`` buffers
    reused by every push of one env step (taken from ``scratch`` when given)."""

    def __init__(self, z: np.ndarray, scratch: dict[str, np.ndarray] | None = None) -> None:
        batch, n = z.shape
        self.z_i, self.z_j = z[:, :, None], z[:, None, :]
        if scratch is None:
            scratch = {
                "delta": np.empty((batch, n, n), dtype=np.complex64),
                "dist": np.empty((batch, n, n), dtype=np.float32),
                "close": np.empty((batch, n, n), dtype=bool),
                "shift": np.empty((batch, n), dtype=np.complex64),
            }
        self.delta, self.dist, self.close, self.shift = scratch["delta"], scratch["dist"], scratch["close"], scratch["shift"]


class SMAXWorld:
    """B SMAX worlds stepped together; every method is a function of an ``SMAXState``.

    Keyword arguments mirror ``jaxmarl.environments.smax.SMAX`` (defaults of jaxmarl 0.2.0).
    ``observation_type`` must be ``"unit_list"`` and ``action_type`` ``"discrete"``: the conic
    observation and the continuous action decoding are not ported.

    Actions are ``[B, N]`` ints, each unit in its own indexing: 0-3 move N/E/S/W, 4 stop,
    5 + k attack slot k (ally slot k = enemy k; enemy slot k = ally n_allies - 1 - k).
    """

    def __init__(
        self,
        map_name: str = "3m",
        *,
        scenario: Scenario | None = None,
        max_steps: int = 100,
        map_width: float = 32.0,
        map_height: float = 32.0,
        walls_cause_death: bool = True,
        see_enemy_actions: bool = True,
        won_battle_bonus: float = 1.0,
        use_self_play_reward: bool = False,
        time_per_step: float = 1.0 / 16,
        world_steps_per_env_step: int = 8,
        observation_type: str = "unit_list",
        action_type: str = "discrete",
        unit_type_velocities: np.ndarray | None = None,
        unit_type_attacks: np.ndarray | None = None,
        unit_type_attack_ranges: np.ndarray | None = None,
        unit_type_sight_ranges: np.ndarray | None = None,
        unit_type_radiuses: np.ndarray | None = None,
        unit_type_health: np.ndarray | None = None,
        unit_type_weapon_cooldowns: np.ndarray | None = None,
    ) -> None:
        if observation_type != "unit_list":
            raise ValueError(f"observation_type {observation_type!r} is not ported; only 'unit_list'")
        if action_type != "discrete":
            raise ValueError(f"action_type {action_type!r} is not ported; only 'discrete'")
        self.map_name = map_name
        self.scenario = scenario if scenario is not None else map_name_to_scenario(map_name)
        self.num_allies = self.scenario.num_allies
        self.num_enemies = self.scenario.num_enemies
        self.num_units = n = self.num_allies + self.num_enemies
        self.max_steps = int(max_steps)
        self.map_width, self.map_height = float(map_width), float(map_height)
        self.walls_cause_death = bool(walls_cause_death)
        self.see_enemy_actions = bool(see_enemy_actions)
        self.won_battle_bonus = float(won_battle_bonus)
        self.use_self_play_reward = bool(use_self_play_reward)
        self.time_per_step = float(time_per_step)
        self.world_steps_per_env_step = int(world_steps_per_env_step)

        self.unit_type_velocities = stats_array("unit_type_velocities", unit_type_velocities)
        self.unit_type_attacks = stats_array("unit_type_attacks", unit_type_attacks)
        self.unit_type_attack_ranges = stats_array("unit_type_attack_ranges", unit_type_attack_ranges)
        self.unit_type_sight_ranges = stats_array("unit_type_sight_ranges", unit_type_sight_ranges)
        self.unit_type_radiuses = stats_array("unit_type_radiuses", unit_type_radiuses)
        self.unit_type_health = stats_array("unit_type_health", unit_type_health)
        self.unit_type_weapon_cooldowns = stats_array("unit_type_weapon_cooldowns", unit_type_weapon_cooldowns)
        # One gather per step fetches every per-unit constant: columns of _type_table.
        self._type_table = np.stack(
            [
                self.unit_type_velocities * np.float32(self.time_per_step),
                self.unit_type_attack_ranges,
                self.unit_type_attacks,
                self.unit_type_weapon_cooldowns,
                self.unit_type_radiuses,
                self.unit_type_health,
            ],
            axis=1,
        ).astype(np.float32)

        self.team = (np.arange(n) >= self.num_allies)
        self.num_actions_per_unit = np.where(
            self.team, N_MOVE_ACTIONS + self.num_allies, N_MOVE_ACTIONS + self.num_enemies
        )
        self.num_ally_actions = N_MOVE_ACTIONS + self.num_enemies
        self.num_enemy_actions = N_MOVE_ACTIONS + self.num_allies
        width = N_MOVE_ACTIONS + max(self.num_allies, self.num_enemies)
        # attack_targets[i, a]: the unit attacked by unit i's action a, or i itself for
        # non-attacks (an attack on oneself is never valid, so non-attacks need no extra mask)
        target = np.repeat(np.arange(n)[:, None], width, axis=1)
        for i in range(n):
            for k in range(self.num_actions_per_unit[i] - N_MOVE_ACTIONS):
                target[i, N_MOVE_ACTIONS + k] = self.num_allies + k if i < self.num_allies else self.num_allies - 1 - k
        self.attack_targets = target
        self._target_ravel = target.reshape(-1)
        self._action_row = np.arange(n) * width  # actions + _action_row index _target_ravel
        self._moves = np.zeros((width, 2), dtype=np.float32)
        self._moves[:4] = _MOVES
        self._teams_row = self.team.astype(np.float32)
        self._map_size = np.asarray([self.map_width, self.map_height], dtype=np.float32)
        self._off_diagonal = (1.0 - np.eye(n)).astype(np.float32)
        self._dt = np.float32(self.time_per_step)
        self._three_dt = np.float32(3 * self.time_per_step)
        self._zero = np.float32(0.0)
        self._half = np.float32(0.5)
        self._touch = np.float32(5e-7)
        self._eps = np.float32(1e-6)
        self._one = np.float32(1.0)
        self._halves_c = np.full(n, 0.5, dtype=np.complex64)
        # integer damages sum exactly in float64, so the float64 hits need no float32 rounding
        self._exact_hits = bool(np.all(self.unit_type_attacks == np.round(self.unit_type_attacks)))
        self._offsets_cache: dict[int, np.ndarray] = {}
        self._scratch_cache: dict[int, dict[str, np.ndarray]] = {}
        self._type_cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}  # a few recent unit_types
        # True: every step takes the literal path (mask rebuild checks every fired substep, all
        # units wall-checked), as for hand-made states; the tests compare both paths
        self._literal = False
        self._all_alive_limits: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._half_size = self._map_size / np.float32(2.0)
        self._zero_0d, self._dt_0d = np.zeros((), np.float32), np.asarray(self._dt, np.float32)
        self._eps_0d, self._one_0d = np.asarray(self._eps, np.float32), np.ones((), np.float32)
        self._team_starts = np.asarray([0, self.num_allies])
        self.observer = Observer(
            self.num_allies, self.num_enemies, self.unit_type_health, self.unit_type_sight_ranges,
            self.unit_type_weapon_cooldowns, self.map_width, self.map_height, self.see_enemy_actions,
            self.unit_type_attack_ranges,
        )
        self.obs_dim = self.observer.obs_dim
        self.state_dim = self.observer.state_dim

    # ----------------------------------------------------------------------------- reset
    def reset(self, rng: RNG, batch_size: int) -> SMAXState:
        """B fresh worlds (every field ``[B, N, ...]``): start positions (standard or SMACv2),
        full health, zero cooldowns and previous actions, one push pass, no wall check."""
        positions, types = reset_layout(self, rng, batch_size)
        alive = np.ones((batch_size, self.num_units), dtype=bool)
        radius = self.unit_type_radiuses[types]
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        self._push(positions.view(np.complex64)[..., 0], (radius[:, :, None] + radius[:, None, :]) * self._off_diagonal)
        return SMAXState(
            unit_positions=positions,
            unit_alive=alive,
            unit_teams=np.broadcast_to(self._teams_row, (batch_size, self.num_units)).copy(),
            unit_health=self.unit_type_health[types],
            unit_types=types.astype(np.uint8),
            unit_weapon_cooldowns=np.zeros((batch_size, self.num_units), dtype=np.float32),
            prev_movement_actions=np.zeros((batch_size, self.num_units, 2), dtype=np.float32),
            prev_attack_actions=np.zeros((batch_size, self.num_units), dtype=np.int32),
            step=np.zeros(batch_size, dtype=np.int32),
            done=np.zeros(batch_size, dtype=bool),
        )

    # ------------------------------------------------------------------------------ step
    def check_actions(self, actions: np.ndarray, batch_size: int) -> np.ndarray:
        """Validate ``actions [B, N]`` (integers, 0 <= a < 5 + other team size); int64 copy."""
        actions = np.asarray(actions)
        if actions.shape != (batch_size, self.num_units):
            raise ValueError(f"SMAX actions must have shape {(batch_size, self.num_units)} (envs, units), got {actions.shape}")
        if not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"SMAX actions must be integers, got dtype {actions.dtype}")
        actions = actions.astype(np.int64)
        bad = (actions < 0) | (actions >= self.num_actions_per_unit)
        if bad.any():
            env, unit = np.argwhere(bad)[0]
            raise ValueError(
                f"SMAX env {env}, unit {unit}: action {actions[env, unit]} is out of range "
                f"[0, {self.num_actions_per_unit[unit]})"
            )
        return actions

    def step(self, state: SMAXState, actions: np.ndarray, rng: RNG) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """One env step (8 world substeps) of every env.

        actions: [B, N] int. Returns ``(next_state, rewards [B, 2] float32 for (allies,
        enemies), done [B] bool)``. Envs whose ``state.done`` is already True are returned
        unchanged with reward 0. Draws one ``[B, substeps, N]`` block for the cooldown jitter.
        """
        batch = state.validate(self.num_units)
        return self.step_unchecked(state, self.check_actions(actions, batch), rng)

    def step_unchecked(self, state: SMAXState, actions: np.ndarray, rng: RNG) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """``step`` for a state and int64 actions already known to be valid.

        Envs are independent, so large batches of large maps are stepped in blocks of envs
        (about ``_PAIRS_PER_BLOCK`` unit pairs each) whose pairwise arrays stay in cache.
        """
        batch, n = state.unit_alive.shape
        jitter = uniform(rng, batch, (self.world_steps_per_env_step, n))
        block = max(1, _PAIRS_PER_BLOCK // (n * n))
        if batch <= block:
            return self._step_block(state, actions, jitter)
        count = -(-batch // block)
        size = -(-batch // count)
        parts = [self._step_block(state.index(slice(a, a + size)), actions[a : a + size], jitter[a : a + size])
                 for a in range(0, batch, size)]
        merged = {f.name: np.concatenate([getattr(p[0], f.name) for p in parts]) for f in fields(SMAXState)
                  if f.name not in ("unit_teams", "unit_types")}
        next_state = SMAXState(unit_teams=state.unit_teams, unit_types=state.unit_types, **merged)
        return next_state, np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])

    def _step_block(self, state: SMAXState, actions: np.ndarray, jitter: np.ndarray) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """``step_unchecked`` of one block of envs with its cooldown jitter ``[B, substeps, N]``.

        The substep loop writes into buffers allocated once per env step with ``out=``
        ufuncs, so that a substep costs ~25 numpy calls (their fixed cost dominates small maps).
        """
        batch, n = state.unit_alive.shape
        substeps = self.world_steps_per_env_step
        dt, zero = self._dt, self._zero

        constants, reach = self._type_terms(state.unit_types)  # [B, N, 6], [B, N, N]
        attack_range = constants[..., 1]
        damage = constants[..., 2]
        moves = self._moves[actions]  # [B, N, 2]
        step_xy = moves * constants[..., 0, None]
        flat_target = self._target_ravel[actions + self._action_row] + self._batch_offsets(batch)  # [B, N]
        target_bins = flat_target.reshape(-1)
        attacking = actions >= N_MOVE_ACTIONS
        any_attack = _count_nonzero(attacking) > 0
        # cooldown after a shot: base + U(-dt, 2 dt), one draw per unit and substep
        reloads = constants[:, None, :, 3] + (jitter * self._three_dt - dt)

        xy = state.unit_positions.copy()
        z = xy.view(np.complex64)[..., 0]  # the same memory as x + iy, for one-op distances
        zf = z.reshape(-1)
        health = state.unit_health.copy()
        health_flat = health.reshape(-1)
        cooldown = state.unit_weapon_cooldowns.copy()
        alive = state.unit_alive
        # In every state a step can reach, alive <=> health > 0 and dead units lie inside the map.
        # Then a death shows as an alive unit with health <= 0 (health is clamped at 0 only
        # then), and dead units, which never move, cannot meet a wall again. Hand-made states
        # that break this take the literal path (strict).
        n_alive = _count_nonzero(alive)
        strict = (self._literal or _count_nonzero((health > zero) != alive) > 0 or _count_nonzero(health < zero) > 0
                  or (n_alive < alive.size and self._dead_outside(xy, alive)))
        half_size = self._half_size
        wall_limit, death_limit = self._limits(alive, strict, half_size)
        moving, range_if_hit, pair_reach, reach_touch = self._alive_terms(
            alive, step_xy, attacking, flat_target, reach, attack_range, n_alive)
        scratch = self._scratch(batch)
        work = _PushWork(z, scratch)
        to_target, target_dist, fires, ready, shot = (
            scratch["to_target"], scratch["target_dist"], scratch["fires"], scratch["ready"], scratch["shot"])
        shot_flat = shot.reshape(-1)
        wall_dev, wall_hit, dying = scratch["wall_dev"], scratch["wall_hit"], scratch["dying"]
        zero, dt = self._zero_0d, self._dt_0d  # 0-d arrays: cheaper ufunc operands than scalars
        sparse = n > _DENSE_PUSH_MAX_UNITS
        check_push = sparse or batch <= 2  # dense: compute unconditionally (overlaps are common)
        z_i, z_j, delta, dist, shift = work.z_i, work.z_j, work.delta, work.dist, work.shift
        eps, one, halves = self._eps_0d, self._one_0d, self._halves_c
        size = self._map_size
        exact_hits = self._exact_hits
        damaged = False
        for s in range(substeps):
            fired = False
            if any_attack:
                # range, aliveness and cooldown are read at the start of the substep
                zf.take(flat_target, out=to_target, mode="wrap")
                np.subtract(to_target, z, out=to_target)
                np.abs(to_target, out=target_dist)
                np.less(target_dist, range_if_hit, out=fires)  # False unless the unit can hit
                np.less_equal(cooldown, zero, out=ready)
                np.logical_and(fires, ready, out=fires)
                fired = _count_nonzero(fires) > 0
            if fired:
                np.multiply(damage, fires, out=shot)
                hits = np.bincount(target_bins, weights=shot_flat, minlength=batch * n)
                if not exact_hits:
                    hits = hits.astype(np.float32)
                np.subtract(health_flat, hits, out=health_flat, casting="unsafe")
                if strict:
                    np.maximum(health, zero, out=health)
                np.subtract(cooldown, dt, out=cooldown)
                np.copyto(cooldown, reloads[:, s], where=fires)
            else:
                np.subtract(cooldown, dt, out=cooldown)
            np.add(xy, moving, out=xy)
            walled = False
            # clipping and the wall kill matter only once a coordinate reaches 0 or the map size:
            # |xy - size / 2| >= size / 2 (rounding is monotone, so no touch is missed; a false
            # alarm runs the exact test, a no-op). Dead units never move, so unless the state is
            # odd they cannot meet a wall again: their limit is inf
            np.subtract(xy, half_size, out=wall_dev)
            np.abs(wall_dev, out=wall_dev)
            np.greater_equal(wall_dev, wall_limit, out=wall_hit)
            at_wall = _count_nonzero(wall_hit) > 0
            if at_wall:
                np.minimum(np.maximum(xy, zero, out=xy), size, out=xy)
                if self.walls_cause_death:
                    touching = np.logical_or.reduce((xy <= zero) | (xy >= size), axis=-1)
                    np.copyto(health, zero, where=touching)
                    walled = True
            if fired or walled:
                damaged = True
                if strict:
                    new_alive = health > zero
                    died = _count_nonzero(new_alive != alive) > 0
                else:
                    # an alive unit at health <= 0 (dead units have limit -inf)
                    died = _count_nonzero(np.less_equal(health, death_limit, out=dying)) > 0
                    if died:
                        np.maximum(health, zero, out=health)
                        new_alive = health > zero
                if died:
                    if strict:  # units may also come back to life: rebuild every term
                        alive = new_alive
                        moving, range_if_hit, pair_reach, reach_touch = self._alive_terms(
                            alive, step_xy, attacking, flat_target, reach, attack_range, _count_nonzero(alive))
                    else:  # only deaths: zero the rows and columns of the units that just died
                        envs, units = np.nonzero(alive & ~new_alive)
                        alive = new_alive
                        if pair_reach is reach:  # the cached all-alive array
                            pair_reach = reach.copy()
                        pair_reach[envs, units, :] = 0.0
                        pair_reach[envs, :, units] = 0.0
                        reach_touch[envs, units, :] = -self._touch
                        reach_touch[envs, :, units] = -self._touch
                        moving[envs, units] = 0.0  # a fresh array of this step
                        range_if_hit = attack_range * (attacking & alive & alive.reshape(-1)[flat_target])
                    n_alive = _count_nonzero(alive)
                    wall_limit, death_limit = self._limits(alive, strict, half_size)
            if check_push:
                self._push(z, pair_reach, work, reach_touch)
            else:  # _dense_push, inlined
                np.subtract(z_i, z_j, out=delta)
                np.abs(delta, out=dist)
                np.add(dist, eps, out=dist)
                np.divide(pair_reach, dist, out=dist)
                np.subtract(dist, one, out=dist)
                np.maximum(dist, zero, out=dist)
                np.multiply(delta, dist, out=delta)
                np.add(z, np.dot(delta, halves, out=shift), out=z)

        prev_attack = (actions * attacking).astype(np.int32)
        next_state = SMAXState(
            unit_positions=xy,
            unit_alive=alive.copy() if alive is state.unit_alive else alive,
            unit_teams=state.unit_teams,
            unit_health=health,
            unit_types=state.unit_types,
            unit_weapon_cooldowns=cooldown,
            prev_movement_actions=moves,
            prev_attack_actions=prev_attack,
            step=state.step + 1,
            done=state.done,
        )
        rewards, allies_dead, enemies_dead = self._reward(state.unit_health, health, constants[..., 5], alive, damaged)
        # the time limit compares the step count before the increment: max_steps + 1 steps
        next_state.done = allies_dead | enemies_dead | (state.step >= self.max_steps)
        if _count_nonzero(state.done) > 0:
            next_state.restore(state.done, state)
            rewards[state.done] = 0.0
        return next_state, rewards, next_state.done.copy()

    def _limits(self, alive: np.ndarray, strict: bool, half_size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(wall_limit [B, N, 2], death_limit [B, N])`` of the substep loop: the wall test's
        size / 2 (inf for dead units unless ``strict``) and 0 (-inf for dead units)."""
        if strict:
            return np.broadcast_to(half_size, alive.shape + (2,)), None
        if _count_nonzero(alive) == alive.size:  # all alive: constants, cached per B
            limits = self._all_alive_limits.get(alive.shape)
            if limits is None:
                limits = self._all_alive_limits[alive.shape] = (
                    np.ascontiguousarray(np.broadcast_to(half_size, alive.shape + (2,))),
                    np.zeros(alive.shape, dtype=np.float32),
                )
            return limits
        inf = np.float32(np.inf)
        wall_limit = np.where(alive[..., None], half_size, inf)
        death_limit = np.where(alive, self._zero, -inf)
        return wall_limit, death_limit

    def _dead_outside(self, xy: np.ndarray, alive: np.ndarray) -> bool:
        """Whether a dead unit lies strictly outside the map (only in hand-made states)."""
        if _count_nonzero(alive) == alive.size:
            return False
        outside = np.logical_or.reduce((xy < self._zero) | (xy > self._map_size), axis=-1)
        return _count_nonzero(outside & ~alive) > 0

    def _batch_offsets(self, batch: int) -> np.ndarray:
        """``[B, 1]`` offsets b * N turning unit indices into flat [B * N] indices (cached)."""
        offsets = self._offsets_cache.get(batch)
        if offsets is None:
            offsets = self._offsets_cache[batch] = (np.arange(batch) * self.num_units)[:, None]
        return offsets

    def _alive_terms(self, alive: np.ndarray, step_xy: np.ndarray, attacking: np.ndarray, flat_target: np.ndarray,
                     reach: np.ndarray, attack_range: np.ndarray,
                     n_alive: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The per-substep terms that change only when a unit dies: ``(movement [B, N, 2] (dead
        units stay put), range_if_hit [B, N] (the attack range where an alive attacker aims at
        an alive target, else 0: no distance is below it), pair_reach [B, N, N], pair_reach -
        5e-7)``. ``n_alive``: the number of alive units (all alive needs no masking)."""
        if n_alive == alive.size:
            return step_xy, attack_range * attacking, reach, reach - self._touch
        moving = step_xy * alive[..., None]
        can_hit = attacking & alive & alive.reshape(-1)[flat_target]
        pair_reach = reach * (alive[:, :, None] & alive[:, None, :])
        return moving, attack_range * can_hit, pair_reach, pair_reach - self._touch

    def _type_terms(self, types: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(per-unit constants [B, N, 6] (columns of _type_table), reach [B, N, N] r_i + r_j
        off the diagonal)`` of ``types``; a few recent answers are kept (types rarely change)."""
        key = (types.shape, types.tobytes())
        cached = self._type_cache.get(key)
        if cached is None:
            constants = self._type_table[types]
            radius = constants[..., 4]
            reach = radius[:, :, None] + radius[:, None, :]
            reach *= self._off_diagonal  # the diagonal never pushes (its delta is 0)
            if len(self._type_cache) >= 8:
                self._type_cache.clear()
            cached = self._type_cache[key] = (constants, reach)
        return cached

    def _scratch(self, batch: int) -> dict[str, np.ndarray]:
        """Work buffers of the substep loop for a batch of ``batch`` envs (cached per B)."""
        buffers = self._scratch_cache.get(batch)
        if buffers is None:
            n = self.num_units
            buffers = self._scratch_cache[batch] = {
                "delta": np.empty((batch, n, n), dtype=np.complex64),
                "dist": np.empty((batch, n, n), dtype=np.float32),
                "close": np.empty((batch, n, n), dtype=bool),
                "shift": np.empty((batch, n), dtype=np.complex64),
                "to_target": np.empty((batch, n), dtype=np.complex64),
                "target_dist": np.empty((batch, n), dtype=np.float32),
                "fires": np.empty((batch, n), dtype=bool),
                "ready": np.empty((batch, n), dtype=bool),
                "shot": np.empty((batch, n), dtype=np.float32),
                "wall_dev": np.empty((batch, n, 2), dtype=np.float32),
                "wall_hit": np.empty((batch, n, 2), dtype=bool),
                "dying": np.empty((batch, n), dtype=bool),
            }
        return buffers

    def _reward(self, before: np.ndarray, after: np.ndarray, max_health: np.ndarray, alive: np.ndarray,
                damaged: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rewards ``[B, 2]`` (allies, enemies) and the two wiped-out flags ``[B]``.

        before, after, max_health, alive: [B, N]; ``damaged`` False means no health changed.
        """
        na = self.num_allies
        wiped = ~np.logical_or.reduceat(alive, self._team_starts, axis=1)  # [B, 2]
        allies_dead, enemies_dead = wiped[:, 0], wiped[:, 1]
        rewards = np.zeros((alive.shape[0], 2), dtype=np.float32)
        if not self.use_self_play_reward and damaged:
            lost = (after - before) / max_health
            rewards[:, 0] = np.abs(np.add.reduce(lost[:, na:], axis=1)) / self.num_enemies
            rewards[:, 1] = np.abs(np.add.reduce(lost[:, :na], axis=1)) / self.num_allies
        if _count_nonzero(wiped):
            ally_won = enemies_dead & ~allies_dead
            enemy_won = allies_dead & ~enemies_dead
            if self.use_self_play_reward:
                # zero-sum: +bonus to the winner, -bonus to the loser, 0 to both in a draw
                outcome = ally_won.astype(np.float32) - enemy_won
                rewards[:, 0] = outcome * self.won_battle_bonus
                rewards[:, 1] = -outcome * self.won_battle_bonus
            else:
                rewards[:, 0] += self.won_battle_bonus * ally_won
                rewards[:, 1] += self.won_battle_bonus * enemy_won
        return rewards, allies_dead, enemies_dead

    def _push(self, z: np.ndarray, pair_reach: np.ndarray, work: _PushWork | None = None,
              reach_touch: np.ndarray | None = None) -> None:
        """One simultaneous pass pushing overlapping alive units apart (firmness 1), in place.

        z: [B, N] complex64 positions x + iy; pair_reach: [B, N, N] r_i + r_j for alive pairs
        off the diagonal, else 0. Each unit moves by 1/2 sum_j (p_i - p_j) relu((r_i + r_j) /
        (d_ij + 1e-6) - 1); dead units neither push nor are pushed; no clipping follows.
        ``work`` holds reusable views and buffers of one env step (built here when None);
        ``reach_touch`` is ``pair_reach - 5e-7`` (computed here when None).
        """
        work = _PushWork(z) if work is None else work
        if reach_touch is None:
            reach_touch = pair_reach - self._touch
        delta = np.subtract(work.z_i, work.z_j, out=work.delta)
        dist = np.abs(delta, out=work.dist)
        # relu(R / (d + 1e-6) - 1) > 0 in float32 implies R > d + 9.7e-7 for d < R <= 2.5, so
        # pairs with R <= d + 5e-7 (just touching after an earlier push) are skipped exactly
        close = np.greater(reach_touch, dist, out=work.close)
        if self.num_units > _DENSE_PUSH_MAX_UNITS:
            # many units: only a few pairs overlap, so sum their terms sparsely
            pairs = np.flatnonzero(close)
            if pairs.size == 0:
                return
            overlap = pair_reach.reshape(-1)[pairs] / (dist.reshape(-1)[pairs] + self._eps) - self._one
            np.maximum(overlap, self._zero, out=overlap)
            terms = delta.reshape(-1)[pairs] * overlap
            unit = pairs // self.num_units  # flat index b * N + i of the pushed unit
            size = z.size
            shift = np.bincount(unit, weights=terms.real, minlength=size) + 1j * np.bincount(unit, weights=terms.imag, minlength=size)
            z += (shift.reshape(z.shape) * 0.5).astype(np.complex64)
            return
        if _count_nonzero(close) == 0:
            return
        self._dense_push(z, pair_reach, work, delta_ready=True)

    def _dense_push(self, z: np.ndarray, pair_reach: np.ndarray, work: _PushWork, delta_ready: bool = False) -> None:
        """The push summed over all pairs: non-overlapping pairs add exact zeros."""
        delta, dist = work.delta, work.dist
        if not delta_ready:
            np.subtract(work.z_i, work.z_j, out=delta)
            np.abs(delta, out=dist)
        dist += self._eps
        overlap = np.divide(pair_reach, dist, out=dist)
        overlap -= self._one
        np.maximum(overlap, self._zero, out=overlap)
        delta *= overlap
        # (sum_j delta_ij w_ij) / 2 as one product with halves: scaling by 1/2 is exact
        z += np.dot(delta, self._halves_c, out=work.shift)

    # ------------------------------------------------------------------------ observers
    def get_obs(self, state: SMAXState, team: int | None = None) -> np.ndarray:
        """unit_list observations ``[B, N, obs_dim]`` (or one team's ``[B, n_team, obs_dim]``)."""
        if team not in (None, 0, 1):
            raise ValueError(f"team must be None (all units), 0 (allies) or 1 (enemies), got {team!r}")
        state.validate(self.num_units)
        return self.observer.unit_list(state, team)

    def get_world_state(self, state: SMAXState) -> np.ndarray:
        """Global state ``[B, 12 N]``, see ``Observer.world_state``."""
        state.validate(self.num_units)
        return self.observer.world_state(state)

    def get_avail_actions(self, state: SMAXState) -> tuple[np.ndarray, np.ndarray]:
        """``(allies [B, n_allies, 5 + n_enemies], enemies [B, n_enemies, 5 + n_allies])`` uint8."""
        state.validate(self.num_units)
        return self.observer.avail_actions(state)
