"""SMAXWorld: a pure, batched port of JaxMARL's two-team SMAX (jaxmarl 0.2.0 semantics, or 0.0.2's).

The rules of a step live in the compiled kernels of ``envs.smax.world_kernels``; this class holds
a world's constants, draws the random numbers (numpy) and checks its inputs.
"""
from __future__ import annotations

import numpy as np

from envs.multiagentenv import check_action_values
from envs.smax import world_kernels as wk
from envs.smax.observations import N_MOVE_ACTIONS, Observer
from envs.smax.scenarios import Scenario, map_name_to_scenario, stats_array
from envs.smax.spawn import reset_layout
from envs.smax.state import SMAXState
from envs.smax.streams import RNG, uniform

# Discrete action -> movement vector; 4 (stop) and every attack action stand still.
_MOVES = np.asarray([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]], dtype=np.float32)
# the JaxMARL releases whose SMAX rules the port follows (docs/smax.md, "jaxmarl 0.0.2")
JAXMARL_VERSIONS = ("0.2.0", "0.0.2")


def check_jaxmarl_version(value: object) -> str:
    """``value`` if it names a ported JaxMARL release; ValueError naming the key and the choices."""
    if not isinstance(value, str) or value not in JAXMARL_VERSIONS:
        raise ValueError(f"jaxmarl_version must be one of {list(JAXMARL_VERSIONS)}, got {value!r}")
    return value


class SMAXWorld:
    """B SMAX worlds stepped together; every method is a function of an ``SMAXState``.

    Keyword arguments mirror ``jaxmarl.environments.smax.SMAX`` (defaults of jaxmarl 0.2.0).
    ``observation_type`` must be ``"unit_list"`` and ``action_type`` ``"discrete"``: the conic
    observation and the continuous action decoding are not ported. ``jaxmarl_version="0.0.2"``
    switches to the rules of jaxmarl 0.0.2 (the JaxMARL paper's release): raw 11-feature
    observations, start centres fixed at (8, 16) and (24, 16), dead units that still move and
    push (docs/smax.md, "jaxmarl 0.0.2").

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
        jaxmarl_version: str = "0.2.0",
    ) -> None:
        self.jaxmarl_version = check_jaxmarl_version(jaxmarl_version)
        # jaxmarl 0.0.2: dead units carry out moves and push (world), raw observations (observer)
        self.jaxmarl_002 = self.jaxmarl_version == "0.0.2"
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
        # the kernels' per-type constants: columns world_kernels.SPEED, ..., HEALTH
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
        self.attack_targets = np.ascontiguousarray(target, dtype=np.int64)
        self._moves = np.zeros((width, 2), dtype=np.float32)
        self._moves[:4] = _MOVES
        self._teams_row = self.team.astype(np.float32)
        # the kernels' scalars: entries world_kernels.DT, THREE_DT, WIDTH, HEIGHT, BONUS
        self._params = np.asarray([self.time_per_step, 3 * self.time_per_step, self.map_width, self.map_height,
                                   self.won_battle_bonus], dtype=np.float32)
        # the world's constants in the order of world_kernels.step_batch's trailing arguments
        self.kernel_constants = (self.attack_targets, self._moves, self._type_table, self._params, self.num_allies,
                                 self.max_steps, self.walls_cause_death, self.use_self_play_reward, self.jaxmarl_002)
        self.observer = Observer(
            self.num_allies, self.num_enemies, self.unit_type_health, self.unit_type_sight_ranges,
            self.unit_type_weapon_cooldowns, self.map_width, self.map_height, self.see_enemy_actions,
            self.unit_type_attack_ranges, raw_features=self.jaxmarl_002,
        )
        self.obs_dim = self.observer.obs_dim
        self.state_dim = self.observer.state_dim

    # ----------------------------------------------------------------------------- reset
    def reset(self, rng: RNG, batch_size: int) -> SMAXState:
        """B fresh worlds (every field ``[B, N, ...]``): start positions (standard or SMACv2),
        full health, zero cooldowns and previous actions, one push pass, no wall check."""
        positions, types = reset_layout(self, rng, batch_size)
        alive = np.ones((batch_size, self.num_units), dtype=bool)
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        types = types.astype(np.uint8)
        wk.push_batch(positions, alive, types, self._type_table)
        return SMAXState(
            unit_positions=positions,
            unit_alive=alive,
            unit_teams=np.broadcast_to(self._teams_row, (batch_size, self.num_units)).copy(),
            unit_health=self.unit_type_health[types],
            unit_types=types,
            unit_weapon_cooldowns=np.zeros((batch_size, self.num_units), dtype=np.float32),
            prev_movement_actions=np.zeros((batch_size, self.num_units, 2), dtype=np.float32),
            prev_attack_actions=np.zeros((batch_size, self.num_units), dtype=np.int32),
            prev_actions=np.zeros((batch_size, self.num_units), dtype=np.int32),
            step=np.zeros(batch_size, dtype=np.int32),
            done=np.zeros(batch_size, dtype=bool),
        )

    # ------------------------------------------------------------------------------ step
    def check_actions(self, actions: np.ndarray, batch_size: int) -> np.ndarray:
        """Validate ``actions [B, N]`` (integers, 0 <= a < 5 + other team size); int64 copy."""
        return check_action_values(actions, (batch_size, self.num_units), self.num_actions_per_unit, unit="unit",
                                   integral_floats=False)

    def step(self, state: SMAXState, actions: np.ndarray, rng: RNG) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """One env step (8 world substeps) of every env.

        actions: [B, N] int. Returns ``(next_state, rewards [B, 2] float32 for (allies,
        enemies), done [B] bool)``. Envs whose ``state.done`` is already True are returned
        unchanged with reward 0. Draws one ``[B, substeps, N]`` block for the cooldown jitter.
        """
        batch = state.validate(self.num_units)
        return self.step_unchecked(state.canonical(), self.check_actions(actions, batch), rng)

    def step_unchecked(self, state: SMAXState, actions: np.ndarray, rng: RNG) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """``step`` for a canonical state (``SMAXState.canonical``) and valid int64 actions."""
        return self.advance(state, actions, uniform(rng, state.batch_size, self.draw_shape))

    @property
    def draw_shape(self) -> tuple[int, int]:
        """The per-env shape of the uniform block one step reads: ``(substeps, N)``."""
        return (self.world_steps_per_env_step, self.num_units)

    def advance(self, state: SMAXState, actions: np.ndarray,
                jitter: np.ndarray) -> tuple[SMAXState, np.ndarray, np.ndarray]:
        """``step_unchecked`` with its cooldown draws ``jitter [B, substeps, N]`` (U[0, 1)) given."""
        # contiguous whatever the rng: one compiled signature per kernel
        jitter = np.ascontiguousarray(jitter, dtype=np.float32)
        (positions, alive, health, cooldowns, moves, attacks, last_actions, step, done, rewards) = wk.step_batch(
            state.unit_positions, state.unit_alive, state.unit_health, state.unit_weapon_cooldowns,
            state.unit_types, state.prev_movement_actions, state.prev_attack_actions, state.prev_actions, state.step,
            state.done, actions, jitter, *self.kernel_constants,
        )
        next_state = SMAXState(
            unit_positions=positions, unit_alive=alive, unit_teams=state.unit_teams, unit_health=health,
            unit_types=state.unit_types, unit_weapon_cooldowns=cooldowns, prev_movement_actions=moves,
            prev_attack_actions=attacks, prev_actions=last_actions, step=step, done=done,
        )
        return next_state, rewards, done.copy()

    # ------------------------------------------------------------------------ observers
    def get_obs(self, state: SMAXState, team: int | None = None) -> np.ndarray:
        """unit_list observations ``[B, N, obs_dim]`` (or one team's ``[B, n_team, obs_dim]``)."""
        if team not in (None, 0, 1):
            raise ValueError(f"team must be None (all units), 0 (allies) or 1 (enemies), got {team!r}")
        state.validate(self.num_units)
        return self.observer.unit_list(state.canonical(), team)

    def get_world_state(self, state: SMAXState) -> np.ndarray:
        """Global state ``[B, 12 N]``, see ``Observer.world_state``."""
        state.validate(self.num_units)
        return self.observer.world_state(state.canonical())

    def get_avail_actions(self, state: SMAXState) -> tuple[np.ndarray, np.ndarray]:
        """``(allies [B, n_allies, 5 + n_enemies], enemies [B, n_enemies, 5 + n_allies])`` uint8."""
        state.validate(self.num_units)
        return self.observer.avail_actions(state.canonical())
