"""PettingZoo MPE (mpe2) tasks behind the batched MultiAgentEnv interface.

B PettingZoo parallel envs are stepped in a Python loop (that is PettingZoo itself); everything
around them is written into preallocated arrays. See docs/envs.md for the semantics.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
from mpe2 import simple_spread_v3, simple_tag_v3
from mpe2._mpe_utils.simple_env import SimpleEnv
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import aec_to_parallel_wrapper

from envs.mpe_contact_forces import VectorisedContactForces
from envs.mpe_observe_once import ObserveOncePerWorldState
from envs.mpe_prey import FleePolicy, PreyPhysics
from envs.multiagentenv import MultiAgentEnv, check_batch_size, check_int, check_seed, reject_unknown_env_args

# Discrete action order of mpe2's SimpleEnv._set_action: 1 -> u_x=-1, 2 -> +1, 3 -> u_y=-1, 4 -> +1.
ACTION_NAMES = ["no-op", "left", "right", "down", "up"]


class _SpreadRaw(ObserveOncePerWorldState, simple_spread_v3.raw_env):
    """mpe2's ``simple_spread_v3`` AEC env; each world state's observations are computed once.

    Its contact forces stay mpe2's: only its 3 agent pairs collide (landmarks do not), and for
    the other 12 pairs mpe2 returns at once, so ``contact_forces`` would gain about 3 µs a step.
    """


class _TagRaw(ObserveOncePerWorldState, VectorisedContactForces, simple_tag_v3.raw_env):
    """mpe2's ``simple_tag_v3`` AEC env; each world state's observations are computed once,
    and the contact forces of a world step in one vectorised call."""


def parallel_env_fn(raw_env: type[SimpleEnv]) -> Callable[..., ParallelEnv]:
    """A constructor of PettingZoo parallel envs: ``aec_to_parallel_wrapper(raw_env(**kwargs))``.

    mpe2's own ``parallel_env`` puts ``AssertOutOfBoundsWrapper`` and ``OrderEnforcingWrapper``
    between the two. Their checks are ``_MPEBatchEnv``'s own (every action is range-checked,
    step and the getters require a reset), but every attribute the parallel wrapper reads
    (agents, rewards, terminations, ... about 50 per env step) passes through both wrappers'
    ``__getattr__``; without them an env step takes about 2/3 of the time, with the same values.
    """

    def make(**kwargs: Any) -> ParallelEnv:
        return aec_to_parallel_wrapper(raw_env(**kwargs))

    return make


spread_parallel_env = parallel_env_fn(_SpreadRaw)
tag_parallel_env = parallel_env_fn(_TagRaw)


def env_seeds(seed: int | None, batch_size: int) -> list[int]:
    """The PettingZoo reset seed of each env b: ``SeedSequence(seed, spawn_key=(b,))`` -> one uint64.

    The seed of env b does not depend on ``batch_size``, so env b behaves as in any other batch
    size. ``seed=None`` draws fresh entropy once and derives all B seeds from it.
    """
    seed = check_seed(seed)
    entropy = np.random.SeedSequence().entropy if seed is None else seed
    return [
        int(np.random.SeedSequence(entropy, spawn_key=(b,)).generate_state(1, np.uint64)[0])
        for b in range(batch_size)
    ]


class _MPEBatchEnv(MultiAgentEnv):
    """B mpe2 parallel envs of one task; learners are the first N PettingZoo agents.

    One buffer holds everything: ``_state [B, state_shape]`` float32 is the concatenation of
    all PettingZoo agents' observations in agent order (learners, then scripted agents such as
    the tag prey), i.e. PettingZoo's ``state()``. Each env step writes its row with a single
    ``np.concatenate(..., out=row)``; ``_obs [B, N, obs]`` is a view of its learner columns.
    ``_ended [B]``, ``_truncated [B]`` and ``_running`` (envs whose episode has not ended)
    track the episodes. Getters return copies, so a caller holding an array never sees it
    change under a later step.

    Two things a task may narrow after ``__init__``: ``_reward_names``, the PettingZoo agents
    whose rewards make the team reward (default: the learners), and, with ``_use_state_columns``,
    the global state to the first columns of ``_state`` (default: all of them). A task that
    reports episode statistics (``info["episode_stats"]``) names in ``_stat_agents`` the agents
    whose own rewards its ``_episode_stats`` reads (default: none, and no ``episode_stats``).
    """

    def __init__(
        self,
        batch_size: int,
        max_cycles: int,
        make_env: Callable[[], ParallelEnv],
        n_learners: int,
    ) -> None:
        self.batch_size = check_batch_size(batch_size)
        self.episode_limit = max_cycles
        self.envs: list[ParallelEnv] = [make_env() for _ in range(self.batch_size)]
        names = list(self.envs[0].possible_agents)
        self.agent_names = names[:n_learners]
        self.scripted_names = names[n_learners:]
        self._all_names = names
        self.n_agents = n_learners
        self.n_actions = len(ACTION_NAMES)
        dims = [int(self.envs[0].observation_space(name).shape[0]) for name in names]
        self.obs_shape = dims[0]
        self.state_shape = sum(dims)

        B = self.batch_size
        self._state = np.zeros((B, self.state_shape), dtype=np.float32)
        self._rows = list(self._state)
        self._obs = self._state[:, : self.n_agents * self.obs_shape].reshape(B, self.n_agents, self.obs_shape)
        # Column range of each agent in a state row, to name the agent of a non-finite entry.
        ends = np.cumsum(dims)
        self._segments = [(name, end - dim, end) for name, dim, end in zip(names, dims, ends.tolist())]
        self._flat_state = self._state.reshape(-1)
        self._zeros = np.zeros(self._flat_state.size, dtype=np.float32)
        self._avail = np.ones((B, self.n_agents, self.n_actions), dtype=np.uint8)
        self._ended = np.zeros(B, dtype=bool)
        self._truncated = np.zeros(B, dtype=bool)
        self._running = 0
        self._was_reset = False
        self._reward_names = list(self.agent_names)
        self._stat_agents: list[str] = []
        self._state_view = self._state

    def _use_state_columns(self, n_columns: int) -> None:
        """Make the global state the first ``n_columns`` of each ``_state`` row (a view)."""
        self.state_shape = n_columns
        self._state_view = self._state[:, :n_columns]

    def _scripted_actions(self) -> np.ndarray:
        """Actions of the scripted agents ``[B, M]`` for the coming step, from ``_state``."""
        return np.zeros((self.batch_size, 0), dtype=np.int64)

    def _episode_stats(self, agent_rewards: np.ndarray) -> dict[str, np.ndarray]:
        """``info["episode_stats"]`` of one step, ``{name: [B] float}``, from the own rewards
        ``[B, K]`` float64 of the K ``_stat_agents`` in that step (0 for an env that had ended).
        Only called when ``_stat_agents`` is not empty."""
        return {}

    def _check_finite(self) -> None:
        # row . 0 is exactly 0 for a finite row and NaN as soon as one entry is inf or NaN: one
        # cheap BLAS call on the common path, with no overflow false alarms.
        if self._flat_state.dot(self._zeros) != 0.0:
            b = int(np.flatnonzero(~np.isfinite(self._state).all(axis=1))[0])
            for name, start, end in self._segments:
                if not np.isfinite(self._state[b, start:end]).all():
                    raise RuntimeError(
                        f"env {b}, agent {name}: PettingZoo returned a non-finite observation "
                        f"{self._state[b, start:end].tolist()}"
                    )

    def _validated_rows(self, actions: np.ndarray) -> list[list[int]]:
        """actions [B, N] -> the same actions as B lists of N Python ints.

        An integer array of the right shape with every env running is range-checked on the
        Python ints PettingZoo needs anyway; anything else goes through ``check_actions``,
        which raises the ValueError naming env, agent and action. Every action is always
        available here, so the fast path accepts exactly what ``check_actions`` would.
        """
        actions = np.asarray(actions)
        if (actions.shape == (self.batch_size, self.n_agents) and actions.dtype.kind in "iu"
                and self._running == self.batch_size):
            rows = actions.tolist()
            if min(map(min, rows)) >= 0 and max(map(max, rows)) < self.n_actions:
                return rows
        return self.check_actions(actions, ~self._ended).tolist()

    def _require_reset(self) -> None:
        if not self._was_reset:
            raise RuntimeError(f"{type(self).__name__}: call reset() before step() or the getters")

    def reset(self, seed: int | None = None) -> None:
        """Start B episodes; env b is reset with PettingZoo seed ``env_seeds(seed, B)[b]``."""
        names = self._all_names
        for env, row, env_seed in zip(self.envs, self._rows, env_seeds(seed, self.batch_size)):
            obs, _ = env.reset(seed=env_seed)
            np.concatenate([obs[name] for name in names], out=row)
        self._ended[:] = False
        self._truncated[:] = False
        self._running = self.batch_size
        self._was_reset = True
        self._check_finite()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """actions [B, N] int -> (reward [B] float32, terminated [B] bool, info): info holds
        ``"truncated"`` [B] bool, and ``"episode_stats"`` where the task has ``_stat_agents``."""
        self._require_reset()
        rows = self._validated_rows(actions)
        if self.scripted_names:
            rows = [row + scripted for row, scripted in zip(rows, self._scripted_actions().tolist())]
        reward = np.zeros(self.batch_size, dtype=np.float32)
        names = self._all_names
        rewarded = self._reward_names
        stat_agents = self._stat_agents
        # The team reward sums only _reward_names; a statistic may need another agent's own
        # reward (Tag's contacts: a predator's, under every team_reward), kept here per env.
        agent_rewards = np.zeros((self.batch_size, len(stat_agents)))
        all_running = self._running == self.batch_size
        for b in range(self.batch_size) if all_running else np.flatnonzero(~self._ended).tolist():
            obs, rew, term, trunc, _ = self.envs[b].step(dict(zip(names, rows[b])))
            np.concatenate([obs[name] for name in names], out=self._rows[b])
            reward[b] = sum(rew[name] for name in rewarded)
            if stat_agents:
                agent_rewards[b] = [rew[name] for name in stat_agents]
            terminal = any(term.values())
            if terminal or any(trunc.values()):
                self._ended[b] = True
                self._truncated[b] = not terminal
                self._running -= 1
        self._check_finite()
        info = {"truncated": self._truncated.copy()}
        if stat_agents:
            info["episode_stats"] = self._episode_stats(agent_rewards)
        return reward, self._ended.copy(), info

    def get_obs(self) -> np.ndarray:
        """Learners' observations ``[B, N, obs_shape]`` float32, in PettingZoo agent order."""
        self._require_reset()
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        """All agents' observations concatenated ``[B, state_shape]`` (= PettingZoo ``state()``),
        or the first of them where the task narrowed it (``_use_state_columns``)."""
        self._require_reset()
        return self._state_view.copy()

    def get_avail_actions(self) -> np.ndarray:
        """Every move is always available: ones ``[B, N, 5]`` uint8."""
        return self._avail.copy()

    def get_env_info(self) -> dict[str, Any]:
        """Sizes for the learner plus ``action_names`` and the PettingZoo ``agent_names``."""
        return {
            "n_agents": self.n_agents,
            "n_actions": self.n_actions,
            "obs_shape": self.obs_shape,
            "state_shape": self.state_shape,
            "episode_limit": self.episode_limit,
            "action_names": list(ACTION_NAMES),
            "agent_names": list(self.agent_names),
        }

    def render(self, index: int = 0) -> np.ndarray:
        """RGB frame ``[700, 700, 3]`` uint8 of env ``index`` now: mpe2's drawing with each
        learner's number (1 .. N, the agent order of the batch) at its centre.

        This is what PettingZoo's ``render()`` returns in ``rgb_array`` mode, taken from the
        unwrapped env's ``draw()`` and off-screen surface (which every mpe2 env has), so the envs
        need no render mode chosen at construction.
        """
        import pygame

        raw = self.envs[index].unwrapped
        raw.draw()
        # mpe2 draws no names for silent agents; label them on its surface with its own camera
        # (centred on the origin, zoomed so that the farthest entity sits at 90% of the half-size).
        cam_range = np.abs(np.array([e.state.p_pos for e in raw.world.entities])).max()
        half = np.array([raw.width // 2, raw.height // 2], dtype=np.float64)
        for number, agent in enumerate(raw.world.agents[: self.n_agents], start=1):
            centre = agent.state.p_pos * np.array([1.0, -1.0]) / cam_range * half * 0.9 + half
            rect = raw.game_font.get_rect(str(number))
            rect.center = (int(centre[0]), int(centre[1]))
            raw.game_font.render_to(raw.screen, rect, str(number), (255, 255, 255))
        return np.array(pygame.surfarray.pixels3d(raw.screen)).transpose(1, 0, 2)

    def close(self) -> None:
        """Close the wrapped PettingZoo envs."""
        for env in self.envs:
            env.close()


class MPESpreadEnv(_MPEBatchEnv):
    """Cooperative navigation, mpe2 ``simple_spread_v3`` with discrete actions.

    N agents cover N landmarks. obs [B, N, 6N] (18 for N = 3), state [B, N*obs] (54, =
    PettingZoo ``state()``), team reward = sum of the N agents' rewards. Episodes last
    ``max_cycles`` steps and end by truncation; spread has no notion of winning, so ``info``
    has no ``won``.
    """

    def __init__(
        self,
        batch_size: int,
        n_agents: int = 3,
        local_ratio: float = 0.5,
        max_cycles: int = 25,
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown, ["n_agents", "local_ratio", "max_cycles"])
        n_agents = check_int("n_agents", n_agents, 1)
        max_cycles = check_int("max_cycles", max_cycles, 1)
        if not 0.0 <= float(local_ratio) <= 1.0:
            raise ValueError(f"local_ratio must lie in [0, 1], got {local_ratio!r}")
        self.local_ratio = float(local_ratio)

        def make() -> ParallelEnv:
            return spread_parallel_env(
                N=n_agents,
                local_ratio=self.local_ratio,
                max_cycles=max_cycles,
                continuous_actions=False,
            )

        super().__init__(batch_size, max_cycles, make, n_learners=n_agents)


class MPETagEnv(_MPEBatchEnv):
    """Cooperative predator-prey on mpe2 ``simple_tag_v3``: N learning predators vs 1 scripted prey.

    The prey (``agent_0``) flees the nearest predator (``envs.mpe_prey.flee_actions``), reading
    positions and velocities from the observations. obs [B, N, 4+2L+2N+2] (16 for N = 3,
    L = 2), state [B, N*obs + prey obs] (62, = PettingZoo ``state()``), team reward = the
    predators' summed reward (each predator gets +10 per prey-predator contact). No ``won``.
    """

    def __init__(
        self,
        batch_size: int,
        n_agents: int = 3,
        n_obstacles: int = 2,
        max_cycles: int = 25,
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown, ["n_agents", "n_obstacles", "max_cycles"])
        n_agents = check_int("n_agents", n_agents, 1)
        n_obstacles = check_int("n_obstacles", n_obstacles, 0)
        max_cycles = check_int("max_cycles", max_cycles, 1)

        def make() -> ParallelEnv:
            return tag_parallel_env(
                num_good=1,
                num_adversaries=n_agents,
                num_obstacles=n_obstacles,
                max_cycles=max_cycles,
                continuous_actions=False,
            )

        super().__init__(batch_size, max_cycles, make, n_learners=n_agents)
        world = self.envs[0].unwrapped.world
        prey = world.agents[n_agents]
        self.prey_physics = PreyPhysics(
            accel=float(prey.accel),
            max_speed=None if prey.max_speed is None else float(prey.max_speed),
            dt=float(world.dt),
            damping=float(world.damping),
            mass=float(prey.mass),
        )
        # Predator obs: vel, pos (4), obstacles (2L), other predators (2(N-1)), prey (2), prey vel (2).
        # The policy reads whole state rows; it only uses columns of the predators' obs.
        prey_col, D = 4 + 2 * n_obstacles + 2 * (n_agents - 1), self.obs_shape
        self.prey_policy = FleePolicy(
            n_features=self.state_shape,
            offset_cols=[j * D + prey_col for j in range(n_agents)],
            pred_vel_cols=[j * D for j in range(n_agents)],
            prey_vel_col=D - 2,
            phys=self.prey_physics,
        )

    def _scripted_actions(self) -> np.ndarray:
        """The prey's flee move ``[B, 1]``, read off the predators' observations.

        A predator's obs holds its own velocity (columns 0:2), the prey's position relative to
        it and, last, the prey's velocity; the relative position was computed by mpe2 in
        float64, so it is more exact than a difference of two float32 positions.
        """
        return self.prey_policy(self._state)[:, None]
