"""SMAXEnv: the training env (JaxMARL's HeuristicEnemySMAX) behind the project's batched interface."""
from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np

from envs.multiagentenv import MultiAgentEnv, check_batch_size, check_seed, reject_unknown_env_args
from envs.smax.env_kernels import env_step_batch
from envs.smax.heuristic_enemy import HeuristicPolicy, HeuristicPolicyState
from envs.smax.observation_kernels import first_unavailable
from envs.smax.observations import N_MOVE_ACTIONS
from envs.smax.scenarios import UNIT_TYPE_NAMES
from envs.smax.snapshot import SMAXRebuilder
from envs.smax.state import SMAXState
from envs.smax.step_buffers import StepBuffers, state_fields
from envs.smax.streams import EnvStreams
from envs.smax.world import SMAXWorld

MOVE_ACTION_NAMES = ("north", "east", "south", "west", "stop")
_WORLD_KWARGS = tuple(p for p in inspect.signature(SMAXWorld.__init__).parameters if p not in ("self", "map_name", "scenario"))
ENV_ARGS = ("map_name", "reward_scale", "attack_mode", "enemy_shoots") + _WORLD_KWARGS


class SMAXEnv(MultiAgentEnv):
    """B episodes of HeuristicEnemySMAX: the allies learn, the enemies run ``HeuristicPolicy``.

    Shapes: obs ``[B, n_allies, obs_dim]``, state ``[B, 12 N]``, avail ``[B, n_allies, 5 +
    n_enemies]``, reward ``[B]`` = the allies' reward times ``reward_scale``.
    ``info``: ``won [B]`` (terminal ally reward before scaling >= 1, as SMAXLogWrapper) and
    ``truncated [B]`` (ended by the time limit with both teams alive), both bool arrays.
    An ended episode stays ended until ``reset``: its ``terminated``, ``won`` and
    ``truncated`` keep their terminal values, its reward is 0 and its actions are ignored.
    There is no auto-reset. ``episode_limit`` is ``max_steps + 1`` (JaxMARL's off-by-one).

    ``jaxmarl_version`` ("0.2.0", default, or "0.0.2", the JaxMARL paper's release) picks the
    rules (``SMAXWorld``); under "0.0.2" obs are ``[B, n_allies, 11 (N - 1) + 10]`` and
    ``get_env_info`` declares no ``obs_bound`` (the raw features are unbounded).

    Randomness: ``reset(seed)`` derives one stream per env from
    ``numpy.random.default_rng(seed)`` (``EnvStreams.from_seed``); env b's episode depends
    only on ``seed``, b and its ally actions, not on B.
    """

    def __init__(self, batch_size: int, map_name: str = "3m", reward_scale: float = 10.0,
                 attack_mode: str = "closest", enemy_shoots: bool = True, **world_kwargs: Any) -> None:
        reject_unknown_env_args(type(self).__name__, world_kwargs, ENV_ARGS)
        self.batch_size = check_batch_size(batch_size)
        self.reward_scale = np.float32(reward_scale)
        self.world = SMAXWorld(map_name, **world_kwargs)
        self.enemy_policy = HeuristicPolicy(self.world, team=1, shoot=enemy_shoots, attack_mode=attack_mode)
        self._heuristic_draws = math.prod(self.enemy_policy.draw_shape)
        self._world_draws = math.prod(self.world.draw_shape)
        self.n_agents = self.world.num_allies
        self.n_actions = self.world.num_ally_actions
        # done is tested on the step count before its increment: max_steps + 1 steps at most
        self.episode_limit = self.world.max_steps + 1
        self._state: SMAXState | None = None
        self._policy_state: HeuristicPolicyState | None = None
        self._rngs: EnvStreams | None = None
        self._avail: np.ndarray | None = None
        self._obs: np.ndarray | None = None
        self._world_state: np.ndarray | None = None
        self._buffers = (StepBuffers.allocate(self.world, self.batch_size), StepBuffers.allocate(self.world, self.batch_size))
        self._step_parity = 0
        self._won = np.zeros(self.batch_size, dtype=bool)
        self._truncated = np.zeros(self.batch_size, dtype=bool)
        self.unit_rebuilder = SMAXRebuilder(self.world)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self._rngs = EnvStreams.from_seed(check_seed(seed), self.batch_size)
        self._state = self.world.reset(self._rngs, self.batch_size)
        self._avail = self._obs = self._world_state = None
        self._policy_state = self.enemy_policy.initial_state(self.batch_size)
        self._won = np.zeros(self.batch_size, dtype=bool)
        self._truncated = np.zeros(self.batch_size, dtype=bool)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        state = self._state
        active = ~state.done
        ally_actions = self.check_actions(actions, active)  # also computes self._obs of this state
        # one draw for the heuristic's block and the world's, in that order: the values each
        # reads are those of two successive draws
        uniforms = self._rngs.draw((self._heuristic_draws + self._world_draws,))
        # the buffers written two steps ago: nothing outside this class holds them
        out = self._buffers[self._step_parity]
        self._step_parity ^= 1
        env_step_batch(
            state_fields(state), self._obs, ally_actions, self._policy_state.default_target,
            self._policy_state.last_attacked_enemy, uniforms, state_fields(out.state), out.rewards,
            out.obs, out.avail_allies, out.avail_enemies, out.world_state, out.policy_state.default_target,
            out.policy_state.last_attacked_enemy,
            self.world.kernel_constants, self.enemy_policy.kernel_constants, self.world.observer.kernel_constants,
        )
        self._state = out.next_state(state)
        self._obs, self._avail, self._world_state = out.obs, out.avail_allies, out.world_state
        self._policy_state = out.policy_state
        rewards, done = out.rewards, self._state.done.copy()
        ended_now = done & active
        if np.count_nonzero(ended_now):
            self._won |= ended_now & (rewards[:, 0] >= 1.0)
            both_alive = self._state.unit_alive[:, : self.n_agents].any(axis=1) & self._state.unit_alive[:, self.n_agents:].any(axis=1)
            self._truncated |= ended_now & both_alive
        reward = rewards[:, 0] * self.reward_scale  # float32 times float32: a fresh float32 array
        return reward, done, {"won": self._won.copy(), "truncated": self._truncated.copy()}

    def check_actions(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """``MultiAgentEnv.check_actions`` with a compiled test for the common all-valid case.

        Only when the fast test finds a problem (or an unusual dtype) does the base method run,
        so the errors and their messages are exactly the interface's.
        """
        actions_arr = np.asarray(actions)
        if actions_arr.shape == (self.batch_size, self.n_agents) and actions_arr.dtype.kind in "iu":
            # values beyond int64 wrap to negatives here, fail the test and reach the base method;
            # C-contiguous int64 actions are only read, so they need no copy (and any other layout
            # becomes that one: one compiled signature)
            actions_int = np.ascontiguousarray(actions_arr, dtype=np.int64)
            if self._avail is None:
                self._all_obs()
            if first_unavailable(actions_int, self._avail, active) < 0:
                return actions_int
        return super().check_actions(actions, active)

    def get_obs(self) -> np.ndarray:
        return self._all_obs()[:, : self.n_agents].copy()

    def _all_obs(self) -> np.ndarray:
        """Observations of all N units of the current state ``[B, N, obs_dim]``, computed once
        with the avail masks: the allies' part is returned by ``get_obs``, the enemies' part
        drives the next step."""
        if self._obs is None:
            self._obs, self._avail, _ = self.world.observer.observe(self._state)
        return self._obs

    def get_unit_snapshot(self) -> dict[str, np.ndarray]:
        return self.unit_rebuilder.snapshot(self._state)

    def get_state(self) -> np.ndarray:
        if self._world_state is None:
            self._world_state = self.world.observer.world_state(self._state)
        return self._world_state.copy()

    def get_avail_actions(self) -> np.ndarray:
        # computed once per state (with the observations): check_actions and the runner both ask for it
        if self._avail is None:
            self._all_obs()
        return self._avail.copy()

    def get_env_info(self) -> dict[str, Any]:
        info = {
            "n_agents": self.n_agents,
            "n_actions": self.n_actions,
            "obs_shape": self.world.obs_dim,
            "state_shape": self.world.state_dim,
            "episode_limit": self.episode_limit,
            # obs and state are a function of the units' arrays: lets the replay buffer store
            # those instead (buffer_obs_dtype=units)
            "unit_snapshot": self.unit_rebuilder,
            "n_enemies": self.world.num_enemies,
            "action_names": list(MOVE_ACTION_NAMES) + [f"attack-{k}" for k in range(self.n_actions - N_MOVE_ACTIONS)],
            "unit_type_names": list(UNIT_TYPE_NAMES),
            "agent_unit_types": self._agent_unit_types(),
        }
        if not self.world.jaxmarl_002:
            # every jaxmarl 0.2.0 observation feature is normalised into [-1, 1] (docs/smax.md):
            # lets the replay buffer store observations as uint8 codes (buffer_obs_dtype=uint8).
            # 0.0.2's raw last actions and cooldowns have no bound, so it declares none
            info["obs_bound"] = 1.0
        return info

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
