"""The scripted SMAX unit policy (JaxMARL ``create_heuristic_policy``), batched over envs and units.

The rules live in the compiled ``envs.smax.heuristic_kernel``; the random draws are made here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.smax.heuristic_kernel import heuristic_batch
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
        self._stride = world.observer.unit_features  # 13, or 11 in jaxmarl 0.0.2's observation
        self._first_slot = (self.team_size - 1) * self._stride
        self._map_size = np.asarray([world.map_width, world.map_height], dtype=np.float32)
        self._diagonal = np.float32(np.linalg.norm(self._map_size))
        self._attack_range = world.unit_type_attack_ranges
        self._sight_range = world.unit_type_sight_ranges
        # heuristic_kernel's arguments after num_opponents (env_kernels.env_step_batch's heuristic tuple)
        self.kernel_constants = (self._first_slot, self._stride, self._sight_range, self._attack_range,
                                 self._map_size, self._diagonal, attack_mode == "random", self.shoot)

    def initial_state(self, batch_size: int) -> HeuristicPolicyState:
        """No default target yet (zeros) and no last target (-1), for every env and unit."""
        return HeuristicPolicyState(
            default_target=np.zeros((batch_size, self.team_size, 2), dtype=np.float32),
            last_attacked_enemy=np.full((batch_size, self.team_size), -1, dtype=np.int64),
        )

    def __call__(self, obs: np.ndarray, policy_state: HeuristicPolicyState,
                 rng: RNG) -> tuple[np.ndarray, HeuristicPolicyState]:
        """obs: [B, n_team, obs_dim] -> (actions [B, n_team] int64, next policy state).

        Draws one ``[B, 2, n_team, n_opponents]`` block (``draw_shape``): row 0 picks the chase
        target, row 1 the random-mode attack target (drawn in both modes so the streams do not
        depend on it).
        """
        return self.act(obs, policy_state, uniform(rng, np.shape(obs)[0], self.draw_shape))

    @property
    def draw_shape(self) -> tuple[int, int, int]:
        """The per-env shape of the uniform block one call reads."""
        return (2, self.team_size, self.num_opponents)

    def act(self, obs: np.ndarray, policy_state: HeuristicPolicyState,
            uniforms: np.ndarray) -> tuple[np.ndarray, HeuristicPolicyState]:
        """``__call__`` with its uniform block ``[B, *draw_shape]`` float32 in [0, 1) given."""
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        batch = obs.shape[0]
        if obs.shape[1:] != (self.team_size, self.obs_dim):
            raise ValueError(f"heuristic obs must have shape [B, {self.team_size}, {self.obs_dim}], got {obs.shape}")
        last = policy_state.last_attacked_enemy
        if last.shape != (batch, self.team_size) or policy_state.default_target.shape != (batch, self.team_size, 2):
            raise ValueError("heuristic policy state does not match the batch of observations")
        actions, default, next_last = heuristic_batch(
            obs, np.ascontiguousarray(policy_state.default_target, dtype=np.float32),
            np.ascontiguousarray(last, dtype=np.int64), np.ascontiguousarray(uniforms, dtype=np.float32),
            self.num_opponents, *self.kernel_constants,
        )
        return actions, HeuristicPolicyState(default, next_last)
