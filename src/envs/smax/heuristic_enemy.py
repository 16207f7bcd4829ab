"""The scripted SMAX unit policy (JaxMARL ``create_heuristic_policy``), batched over envs and units."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.smax.observations import N_MOVE_ACTIONS, N_OWN_FEATURES, N_UNIT_FEATURES
from envs.smax.streams import RNG, uniform
from envs.smax.world import SMAXWorld

ATTACK_MODES = ("closest", "random")


@dataclass
class HeuristicPolicyState:
    """Per env and unit of the team: ``default_target [B, n, 2]`` float32 (initially 0) and
    ``last_attacked_enemy [B, n]`` int64 (opposing slot, initially -1)."""

    default_target: np.ndarray
    last_attacked_enemy: np.ndarray


class HeuristicPolicy:
    """The heuristic of JaxMARL's HeuristicEnemySMAX for every unit of ``team`` (0 allies, 1 enemies).

    It reads only each unit's unit_list observation. Attack: the sticky last target if still
    shootable (visible and closer than the attack range), else the closest shootable unit
    (``attack_mode="closest"``) or a uniformly random one (``"random"``). Move: towards a
    visible opposing unit drawn uniformly every step, else towards the default target, set on
    the first call to the unit's position reflected through the map centre; the move is the
    argmax over N, E, S, W of the dot product with the direction (ties in that order). It
    attacks whenever it can (if ``shoot``), otherwise moves; it never stops.
    """

    def __init__(self, world: SMAXWorld, team: int, shoot: bool = True, attack_mode: str = "closest") -> None:
        if team not in (0, 1):
            raise ValueError(f"team must be 0 (allies) or 1 (enemies), got {team}")
        if attack_mode not in ATTACK_MODES:
            raise ValueError(f"attack_mode must be one of {ATTACK_MODES}, got {attack_mode!r}")
        self.world, self.team, self.shoot, self.attack_mode = world, team, bool(shoot), attack_mode
        self.team_size = world.num_allies if team == 0 else world.num_enemies
        self.num_opponents = world.num_enemies if team == 0 else world.num_allies
        self.obs_dim = world.obs_dim
        first = (self.team_size - 1) * N_UNIT_FEATURES
        self._opponent_slots = slice(first, first + self.num_opponents * N_UNIT_FEATURES)
        self._map_size = np.asarray([world.map_width, world.map_height], dtype=np.float32)
        self._diagonal = np.float32(np.linalg.norm(self._map_size))
        self._attack_range = world.unit_type_attack_ranges
        self._sight_range = world.unit_type_sight_ranges
        self._zero = np.float32(0.0)
        self._directions = np.asarray([[0.0, 1.0, 0.0, -1.0], [1.0, 0.0, -1.0, 0.0]], dtype=np.float32)
        self._rows_cache: dict[int, np.ndarray] = {}

    def initial_state(self, batch_size: int) -> HeuristicPolicyState:
        """No default target yet (zeros) and no last target (-1), for every env and unit."""
        return HeuristicPolicyState(
            default_target=np.zeros((batch_size, self.team_size, 2), dtype=np.float32),
            last_attacked_enemy=np.full((batch_size, self.team_size), -1, dtype=np.int64),
        )

    def __call__(self, obs: np.ndarray, policy_state: HeuristicPolicyState,
                 rng: RNG) -> tuple[np.ndarray, HeuristicPolicyState]:
        """obs: [B, n_team, obs_dim] -> (actions [B, n_team] int64, next policy state).

        Draws one ``[B, 2, n_team, n_opponents]`` block: row 0 picks the chase target, row 1
        the random-mode attack target (drawn in both modes so the streams do not depend on it).
        """
        obs = np.asarray(obs, dtype=np.float32)
        batch = obs.shape[0]
        if obs.shape[1:] != (self.team_size, self.obs_dim):
            raise ValueError(f"heuristic obs must have shape [B, {self.team_size}, {self.obs_dim}], got {obs.shape}")
        last = policy_state.last_attacked_enemy
        if last.shape != (batch, self.team_size) or policy_state.default_target.shape != (batch, self.team_size, 2):
            raise ValueError("heuristic policy state does not match the batch of observations")
        draws = uniform(rng, batch, (2, self.team_size, self.num_opponents)) + np.float32(1.0)  # for _pick_uniform
        rows = self._row_starts(batch)  # flat index of slot 0 of each (env, unit) row

        own = obs[..., -N_OWN_FEATURES:]
        unit_type = own[..., 4:].argmax(axis=-1)  # a dead unit's zeros read as marine
        own_pos = own[..., 1:3] * self._map_size
        opponents = obs[..., self._opponent_slots].reshape(batch, self.team_size, self.num_opponents, N_UNIT_FEATURES)
        # x and y apart: loops over the opponents, not over pairs of 2 values
        sight = self._sight_range[unit_type][..., None]
        rx = opponents[..., 1] * sight
        ry = opponents[..., 2] * sight
        visible = opponents[..., 0] > self._zero
        dist = np.sqrt(rx * rx + ry * ry)
        shootable = visible & (dist < self._attack_range[unit_type][..., None])
        can_shoot = np.logical_or.reduce(shootable, axis=-1)

        if self.attack_mode == "closest":
            chosen = np.where(shootable, dist, self._diagonal).argmin(axis=-1)
        else:
            chosen = _pick_uniform(shootable, draws[:, 1])
        shootable_flat = shootable.reshape(-1)
        sticky = (last != -1) & shootable_flat[rows + np.maximum(last, 0)]
        chosen = np.where(sticky, last, chosen)
        next_last = np.where(shootable_flat[rows + chosen], chosen, -1)

        first_call = np.logical_and.reduce(policy_state.default_target == self._zero, axis=-1) & (last == -1)
        default = np.where(first_call[..., None], self._map_size - own_pos, policy_state.default_target)
        can_see = np.logical_or.reduce(visible, axis=-1)
        chase = _pick_uniform(visible, draws[:, 0])
        chase_at = rows + chase
        chase_rel = np.empty(own_pos.shape, dtype=np.float32)
        chase_rel[..., 0] = rx.reshape(-1)[chase_at]
        chase_rel[..., 1] = ry.reshape(-1)[chase_at]
        target = np.where(can_see[..., None], own_pos + chase_rel, default)
        # dot products with N, E, S, W; the first maximum wins, so ties go N, E, S, W
        move = np.matmul(target - own_pos, self._directions).argmax(axis=-1)

        actions = np.where(can_shoot, chosen + N_MOVE_ACTIONS, move) if self.shoot else move
        return actions, HeuristicPolicyState(default, next_last)

    def _row_starts(self, batch: int) -> np.ndarray:
        """``[B, n_team]`` flat offsets of each unit's first opposing slot (cached per B)."""
        rows = self._rows_cache.get(batch)
        if rows is None:
            rows = self._rows_cache[batch] = np.arange(batch * self.team_size).reshape(batch, self.team_size) * self.num_opponents
        return rows


def _pick_uniform(mask: np.ndarray, u_plus_one: np.ndarray) -> np.ndarray:
    """Index of a uniformly chosen True entry of ``mask [B, n, K]`` given ``u + 1`` for iid
    ``u [B, n, K]`` in [0, 1): the True entry with the largest ``u`` (0 where the row has no
    True entry)."""
    return (u_plus_one * mask).argmax(axis=-1)
