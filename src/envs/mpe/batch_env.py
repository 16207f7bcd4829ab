"""The batch env that every PettingZoo MPE (mpe2) task shares, behind the MultiAgentEnv interface.

B PettingZoo parallel envs are stepped in a Python loop (that is PettingZoo itself); everything
around them is written into preallocated arrays. ``MPEBatchEnv`` is that batch, ``parallel_env_fn``
builds the parallel envs it steps and ``env_seeds`` seeds them; the tasks (spread.py, tag_flee.py,
facmac_tag.py) subclass it. See docs/envs.md for the semantics.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
from mpe2._mpe_utils.simple_env import SimpleEnv
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import aec_to_parallel_wrapper

from envs.multiagentenv import MultiAgentEnv, check_batch_size, check_seed

# Discrete action order of mpe2's SimpleEnv._set_action: 1 -> u_x=-1, 2 -> +1, 3 -> u_y=-1, 4 -> +1.
ACTION_NAMES = ["no-op", "left", "right", "down", "up"]


def parallel_env_fn(raw_env: type[SimpleEnv]) -> Callable[..., ParallelEnv]:
    """A constructor of PettingZoo parallel envs: ``aec_to_parallel_wrapper(raw_env(**kwargs))``.

    mpe2's own ``parallel_env`` puts ``AssertOutOfBoundsWrapper`` and ``OrderEnforcingWrapper``
    between the two. Their checks are ``MPEBatchEnv``'s own (every action is range-checked,
    step and the getters require a reset), but every attribute the parallel wrapper reads
    (agents, rewards, terminations, ... about 50 per env step) passes through both wrappers'
    ``__getattr__``; without them an env step takes about 2/3 of the time, with the same values.
    """

    def make(**kwargs: Any) -> ParallelEnv:
        return aec_to_parallel_wrapper(raw_env(**kwargs))

    return make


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


class MPEBatchEnv(MultiAgentEnv):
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
        agent_rewards = np.zeros((self.batch_size, len(stat_agents))) if stat_agents else None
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
