"""SMAXEnv: the training env (JaxMARL's HeuristicEnemySMAX) behind the project's batched interface."""
from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from envs.multiagentenv import MultiAgentEnv
from envs.smax.heuristic_enemy import HeuristicPolicy, HeuristicPolicyState
from envs.smax.observations import N_MOVE_ACTIONS, N_UNIT_FEATURES
from envs.smax.scenarios import UNIT_TYPE_NAMES
from envs.smax.state import SMAXState
from envs.smax.streams import EnvStreams
from envs.smax.world import SMAXWorld

MOVE_ACTION_NAMES = ("north", "east", "south", "west", "stop")
STOP = 4
_ENV_KWARGS = ("batch_size", "map_name", "reward_scale", "attack_mode", "enemy_shoots")
_WORLD_KWARGS = tuple(p for p in inspect.signature(SMAXWorld.__init__).parameters if p not in ("self", "map_name", "scenario"))
VALID_KWARGS = _ENV_KWARGS + _WORLD_KWARGS


class SMAXEnv(MultiAgentEnv):
    """B episodes of HeuristicEnemySMAX: the allies learn, the enemies run ``HeuristicPolicy``.

    Shapes: obs ``[B, n_allies, obs_dim]``, state ``[B, 12 N]``, avail ``[B, n_allies, 5 +
    n_enemies]``, reward ``[B]`` = the allies' reward times ``reward_scale``.
    ``info``: ``won [B]`` (terminal ally reward before scaling >= 1, as SMAXLogWrapper) and
    ``truncated [B]`` (ended by the time limit with both teams alive), both bool arrays.
    An ended episode stays ended until ``reset``: its ``terminated``, ``won`` and
    ``truncated`` keep their terminal values, its reward is 0 and its actions are ignored.
    There is no auto-reset. ``episode_limit`` is ``max_steps + 1`` (JaxMARL's off-by-one).

    Randomness: ``reset(seed)`` derives one stream per env from
    ``numpy.random.default_rng(seed)`` (``EnvStreams.from_seed``); env b's episode depends
    only on ``seed``, b and its ally actions, not on B.
    """

    def __init__(self, batch_size: int, map_name: str = "3m", reward_scale: float = 10.0,
                 attack_mode: str = "closest", enemy_shoots: bool = True, **world_kwargs: Any) -> None:
        unknown = sorted(set(world_kwargs) - set(_WORLD_KWARGS))
        if unknown:
            raise TypeError(f"SMAXEnv got unknown env_args {unknown}; valid keys: {', '.join(VALID_KWARGS)}")
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.batch_size = int(batch_size)
        self.reward_scale = float(reward_scale)
        self.world = SMAXWorld(map_name, **world_kwargs)
        self.enemy_policy = HeuristicPolicy(self.world, team=1, shoot=enemy_shoots, attack_mode=attack_mode)
        self.n_agents = self.world.num_allies
        self.n_actions = self.world.num_ally_actions
        # done is tested on the step count before its increment: max_steps + 1 steps at most
        self.episode_limit = self.world.max_steps + 1
        self._state: SMAXState | None = None
        self._policy_state: HeuristicPolicyState | None = None
        self._rngs: EnvStreams | None = None
        self._avail: np.ndarray | None = None
        self._obs: np.ndarray | None = None
        self._obs_buffer: np.ndarray | None = None
        self._won = np.zeros(self.batch_size, dtype=bool)
        self._truncated = np.zeros(self.batch_size, dtype=bool)
        # flat index of each (env, agent) row of the [B, N, A] avail mask
        self._avail_rows = np.arange(self.batch_size * self.n_agents).reshape(self.batch_size, self.n_agents) * self.n_actions
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self._rngs = EnvStreams.from_seed(seed, self.batch_size)
        self._state = self.world.reset(self._rngs, self.batch_size)
        self._avail = self._obs = None
        self._policy_state = self.enemy_policy.initial_state(self.batch_size)
        self._won = np.zeros(self.batch_size, dtype=bool)
        self._truncated = np.zeros(self.batch_size, dtype=bool)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        state = self._state
        active = ~state.done
        ally_actions = self.check_actions(actions, active)
        ally_actions = np.where(active[:, None], ally_actions, STOP)
        enemy_obs = self._all_obs()[:, self.n_agents:]
        enemy_actions, self._policy_state = self.enemy_policy(enemy_obs, self._policy_state, self._rngs)
        joint = np.concatenate([ally_actions, enemy_actions], axis=1)
        self._state, rewards, done = self.world.step_unchecked(state, joint, self._rngs)
        self._avail = self._obs = None
        ended_now = done & active
        if np.count_nonzero(ended_now):
            self._won |= ended_now & (rewards[:, 0] >= 1.0)
            both_alive = self._state.unit_alive[:, : self.n_agents].any(axis=1) & self._state.unit_alive[:, self.n_agents:].any(axis=1)
            self._truncated |= ended_now & both_alive
        reward = (rewards[:, 0] * self.reward_scale).astype(np.float32)
        return reward, done, {"won": self._won.copy(), "truncated": self._truncated.copy()}

    def check_actions(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """``MultiAgentEnv.check_actions`` with a fast path for the common all-valid case.

        Only when the fast test finds a problem (or an unusual dtype) does the base method run,
        so the errors and their messages are exactly the interface's.
        """
        actions_arr = np.asarray(actions)
        if actions_arr.shape == (self.batch_size, self.n_agents) and actions_arr.dtype.kind in "iu":
            actions_int = actions_arr.astype(np.int64)
            in_range = (actions_int >= 0) & (actions_int < self.n_actions)
            if np.count_nonzero(in_range | ~active[:, None]) == actions_int.size:
                avail = self.get_avail_actions().reshape(-1)
                taken = avail[self._avail_rows + np.where(in_range, actions_int, 0)]
                if np.count_nonzero((taken == 1) | ~active[:, None]) == actions_int.size:
                    return actions_int
        return super().check_actions(actions, active)

    def get_obs(self) -> np.ndarray:
        return self._all_obs()[:, : self.n_agents].copy()

    def _all_obs(self) -> np.ndarray:
        """Observations of all N units of the current state ``[B, N, obs_dim]``, computed once:
        the allies' part is returned by ``get_obs``, the enemies' part drives the next step."""
        if self._obs is None:
            if self._avail is None:  # the allies' avail mask comes from the same distances
                # the buffer is reused from state to state: _obs only leaves this class as a copy
                if self._obs_buffer is None:
                    n = self.world.num_units
                    self._obs_buffer = np.empty((self.batch_size, n, n, N_UNIT_FEATURES), dtype=np.float32)
                self._obs, self._avail, _ = self.world.observer.unit_list_and_avail(self._state, out=self._obs_buffer)
            else:
                self._obs = self.world.observer.unit_list(self._state)
        return self._obs

    def get_state(self) -> np.ndarray:
        return self.world.observer.world_state(self._state)

    def get_avail_actions(self) -> np.ndarray:
        # computed once per state: check_actions and the runner both ask for it
        if self._avail is None:
            self._all_obs()  # computes the avail mask with the observations
        return self._avail.copy()

    def get_env_info(self) -> dict[str, Any]:
        return {
            "n_agents": self.n_agents,
            "n_actions": self.n_actions,
            "obs_shape": self.world.obs_dim,
            "state_shape": self.world.state_dim,
            "episode_limit": self.episode_limit,
            # every observation feature is normalised into [-1, 1] (docs/smax.md): lets the
            # replay buffer store observations as uint8 codes (buffer_obs_dtype=uint8)
            "obs_bound": 1.0,
            "n_enemies": self.world.num_enemies,
            "action_names": list(MOVE_ACTION_NAMES) + [f"attack-{k}" for k in range(self.n_actions - N_MOVE_ACTIONS)],
            "unit_type_names": list(UNIT_TYPE_NAMES),
            "agent_unit_types": self._agent_unit_types(),
        }

    def _agent_unit_types(self) -> list[str]:
        """Type name of each ally ("random" on SMACv2 maps, where types are drawn per episode)."""
        scenario = self.world.scenario
        if scenario.smacv2_unit_type_generation:
            return ["random"] * self.n_agents
        return [UNIT_TYPE_NAMES[t] for t in scenario.unit_types[: self.n_agents]]

    def get_state_snapshot(self) -> SMAXState:
        """A copy of the current world state of all B envs."""
        return self._state.copy()

    def render(self, index: int = 0) -> np.ndarray:
        """RGB frame ``[H, W, 3]`` uint8 of env ``index``'s current state."""
        from envs.smax.render import render_state

        return render_state(self.world, self._state, index)
