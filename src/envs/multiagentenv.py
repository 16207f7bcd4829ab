"""The batched multi-agent env interface every env of the registry implements."""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Iterable, Sequence

import numpy as np


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int; ValueError naming ``name`` and the value unless it is an int (not a
    bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def check_batch_size(batch_size: Any) -> int:
    """``batch_size`` as an int >= 1 (``check_int``)."""
    return check_int("batch_size", batch_size, 1)


def check_seed(seed: Any) -> int | None:
    """``seed`` as an int or None; ValueError naming the value unless it is a non-negative int
    (not a bool) or None."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    return int(seed)


def reject_unknown_env_args(env: str, given: Iterable[str], valid: Sequence[str]) -> None:
    """TypeError naming ``env`` (its class), each key of ``given`` that is not in ``valid`` and
    the valid keys: the one way every env refuses env_args it does not take."""
    unknown = sorted(set(given) - set(valid))
    if unknown:
        raise TypeError(f"{env}: unknown env_args {unknown}; valid keys are {list(valid)}")


def check_action_values(actions: Any, shape: tuple[int, int], n_actions: int | np.ndarray,
                        active: np.ndarray | None = None, unit: str = "agent",
                        integral_floats: bool = True) -> np.ndarray:
    """``actions`` (envs, units) as an int64 array, after checking its shape and that each action
    of an ``active [B]`` env (default: every env) is an integer in ``[0, n_actions)``
    (``n_actions``: one bound, or one per unit); the actions of other envs become 0 and are not
    checked. ValueError naming the env, the unit and the action of the first one that fails.
    Integral floats (``2.0``) count as integers unless ``integral_floats`` is False.
    """
    actions = np.asarray(actions)
    if actions.shape != shape:
        raise ValueError(f"actions must have shape {shape} (envs, {unit}s), got {actions.shape}")
    if not np.issubdtype(actions.dtype, np.integer):
        checked = actions if active is None else actions[active]
        floats_ok = integral_floats and np.issubdtype(actions.dtype, np.floating)
        if not floats_ok or not np.all(checked == np.round(checked)):
            raise ValueError(f"actions must be integers, got dtype {actions.dtype}")
    # the range is tested on the given values: a cast first would turn uint64 or inf
    # actions into negative int64s and report those instead
    out_of_range = (actions < 0) | (actions >= n_actions)
    if active is not None:
        out_of_range &= active[:, None]
    if out_of_range.any():
        env, agent = np.argwhere(out_of_range)[0]
        bound = np.broadcast_to(n_actions, shape[1:])[agent]
        raise ValueError(f"env {env}, {unit} {agent}: action {actions[env, agent]} is out of range [0, {bound})")
    if active is not None:
        actions = np.where(active[:, None], actions, 0)
    return actions.astype(np.int64)


class MultiAgentEnv(ABC):
    """B independent episodes of one cooperative task, stepped in lock-step, spoken in arrays.

    Shapes (B = ``batch_size``, N = ``n_agents``, A = ``n_actions``):
      - ``reset(seed)`` starts B fresh episodes; all randomness of the episodes derives from
        ``seed`` (None draws fresh entropy).
      - ``step(actions [B, N] int) -> (reward [B] float32, terminated [B] bool, info)``.
        ``terminated`` is True on the step an episode ends for any reason (a true terminal or
        the time limit); ``info["truncated"] [B] bool`` marks the subset that ended by the time
        limit only (not a terminal for bootstrapping); ``info["won"] [B] bool`` where the task
        has a notion of winning; ``info["episode_stats"]`` ``{name: [B] float}`` where the task
        reports statistics beyond the reward (e.g. Tag's ``prey_contacts``): each entry is the
        step's increment, which the runner sums over each episode's steps like the return and
        logs as ``test_<name>_mean`` (test) and ``<name>_mean`` (train); an env reports the same
        names on every step, or none (never ``return``, ``ep_length`` or ``won``, the runner's
        own). An episode that has ended stays ended until the next ``reset``: its reward is 0
        (its stat increments too), its actions are ignored and not validated.
      - ``get_obs() [B, N, obs_shape] float32``, ``get_state() [B, state_shape] float32``,
        ``get_avail_actions() [B, N, A] uint8`` describe the current (post-step) situation.
      - ``get_env_info()`` holds ``n_agents, n_actions, obs_shape, state_shape,
        episode_limit`` (plus env-specific extras such as ``action_names``). An env whose
        obs and state are a function of a compact per-slot snapshot of its world adds
        ``unit_snapshot``: a ``UnitSnapshotRebuilder``, and implements ``get_unit_snapshot()``,
        the current situation's ``{field: [B, *shape]}`` of the rebuilder's ``fields`` (the
        replay buffer then stores the snapshot instead of obs and state: ``buffer_obs_dtype:
        units``; preflight refuses that key for an env without a rebuilder).

    An action that is unavailable, out of range or of the wrong shape raises ``ValueError``
    naming the env index, the agent and the action (see ``check_actions``).
    """

    batch_size: int
    n_agents: int
    n_actions: int
    episode_limit: int

    @abstractmethod
    def reset(self, seed: int | None = None) -> None:
        """Start B new episodes."""

    @abstractmethod
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every running episode by one step; see the class docstring."""

    @abstractmethod
    def get_obs(self) -> np.ndarray:
        """Per-agent observations ``[B, N, obs_shape]``."""

    @abstractmethod
    def get_state(self) -> np.ndarray:
        """Global state ``[B, state_shape]``."""

    @abstractmethod
    def get_avail_actions(self) -> np.ndarray:
        """Availability masks ``[B, N, n_actions]`` (1 = available)."""

    @abstractmethod
    def get_env_info(self) -> dict[str, Any]:
        """Sizes the learner needs: n_agents, n_actions, obs_shape, state_shape, episode_limit."""

    def close(self) -> None:
        """Release resources (windows, subprocesses)."""

    def check_actions(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Validate ``actions [B, N]`` against shape, range and availability for active envs.

        Returns the actions as an int64 array. Raises ValueError naming env, agent, action.
        """
        actions = check_action_values(actions, (self.batch_size, self.n_agents), self.n_actions, active)
        avail = self.get_avail_actions()
        taken = np.take_along_axis(avail, actions[..., None], axis=-1)[..., 0]
        unavailable = active[:, None] & (taken == 0)
        if unavailable.any():
            env, agent = np.argwhere(unavailable)[0]
            raise ValueError(
                f"env {env}, agent {agent}: action {actions[env, agent]} is not available "
                f"(available: {np.flatnonzero(avail[env, agent]).tolist()})"
            )
        return actions


class UnitSnapshotRebuilder(ABC):
    """Static per-env data that turns the snapshots of an env's ``get_unit_snapshot()`` back
    into the batch fields they determine, so that a replay buffer can store the snapshot alone.

    ``fields``: ``{name: (shape per slot, numpy dtype)}`` of the snapshot; ``rebuilds``:
    ``{batch field: its shape per slot}`` (e.g. ``obs`` ``(n_agents, obs_shape)``, ``state``
    ``(state_shape,)``). ``rebuild`` must give, for the snapshot of a situation, exactly (bit for
    bit) what the env returned in that situation, and zeros where every snapshot field is zero
    (a slot the runner never wrote). It must be picklable (checkpoints and copies of the scheme).
    """

    fields: dict[str, tuple[tuple[int, ...], np.dtype]]
    rebuilds: dict[str, tuple[int, ...]]

    @abstractmethod
    def rebuild(self, snapshot: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``{field: [M, *shape]}`` snapshots (C-contiguous, dtypes of ``fields``) ->
        ``{batch field: [M, *shape] float32}`` for every field of ``rebuilds``."""
