"""EpisodeRunner: steps a batch of envs in lock-step and writes one EpisodeBatch per call."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Callable

import numpy as np
import torch

from components.episode_buffer import EpisodeBatch
from envs import REGISTRY as env_registry
from envs.multiagentenv import MultiAgentEnv

# The runner's own keys of ``train_stats``; every other key is an env's ``episode_stats`` entry.
RUNNER_STATS = ("return", "ep_length", "won")


class EpisodeRunner:
    """Runs ``batch_size_run`` training envs (and a ``test_nepisode``-wide greedy test env).

    ``run(test_mode)`` resets every env, then each step makes ONE batched controller call
    for all envs and agents, until every episode has ended; it returns an EpisodeBatch
    ``[B, episode_limit + 1]`` whose ``filled`` marks each env's transitions. ``t_env`` counts
    env transitions of training episodes. Reset seeds come from a generator seeded by ``seed``.
    An env's ``info["episode_stats"]`` entries are summed per episode like the returns and
    logged as ``test_<name>_mean`` / ``<name>_mean`` (``MultiAgentEnv``).
    """

    def __init__(self, args: SimpleNamespace, logger):
        self.args = args
        self.logger = logger
        self.env = env_registry[args.env](batch_size=args.batch_size_run, **args.env_args)
        self.test_env = env_registry[args.env](batch_size=args.test_nepisode, **args.env_args)
        self.env_info = self.env.get_env_info()
        self.episode_limit = self.env_info["episode_limit"]
        train_seq, test_seq = np.random.SeedSequence(args.seed).spawn(2)
        self.rng = {False: np.random.default_rng(train_seq), True: np.random.default_rng(test_seq)}
        self.t_env = 0
        self.episode = 0
        self.train_stats: dict[str, list[float]] = {key: [] for key in RUNNER_STATS}
        self.log_train_stats_t = -args.runner_log_interval - 1
        self.mac = None

    def setup(self, scheme: dict, groups: dict, preprocess: dict, mac, device: torch.device) -> None:
        self.scheme, self.groups, self.preprocess = scheme, groups, preprocess
        # the replay buffer stores the env's unit snapshot (buffer_obs_dtype: units): written each step
        self.unit_snapshot = any(info.get("unit_snapshot") for info in scheme.values())
        self.mac = mac
        self.device = device

    def get_env_info(self) -> dict:
        return self.env_info

    def run(self, test_mode: bool = False,
            on_step: Callable[[MultiAgentEnv, EpisodeBatch, int], None] | None = None) -> EpisodeBatch:
        """Play one episode in every env (greedy in test mode) and log its returns.

        ``on_step(env, batch, t)``, when given, sees every situation the envs pass through: it is
        called once after the reset (t = 0, before the first action) and once after each env step
        (t = number of steps taken), after ``state``/``obs``/``avail_actions`` of slot t were
        written and before the actions of step t are chosen: ``1 + max episode length`` calls.
        Env b is in a situation of its own episode at t iff t == 0 or ``batch["filled"][b, t - 1]``
        (an ended env keeps its final situation). Used by tools/render_replay.py to take frames.
        """
        env = self.test_env if test_mode else self.env
        n_envs = env.batch_size
        batch = EpisodeBatch(self.scheme, self.groups, n_envs, self.episode_limit + 1,
                             preprocess=self.preprocess, device=self.device)
        env.reset(seed=int(self.rng[test_mode].integers(2**31 - 1)))
        self.mac.init_hidden(n_envs)
        active = np.ones(n_envs, dtype=bool)
        returns = np.zeros(n_envs)
        lengths = np.zeros(n_envs, dtype=np.int64)
        won = np.zeros(n_envs, dtype=bool)
        episode_stats: dict[str, np.ndarray] = {}  # name -> per-env sum [n_envs]
        t = 0
        while True:
            obs, state = env.get_obs(), env.get_state()
            check_finite(obs, state, t)
            situation = {"state": state, "obs": obs, "avail_actions": env.get_avail_actions()}
            if self.unit_snapshot:
                situation.update(env.get_unit_snapshot())
            batch.update(situation, ts=t)
            if on_step is not None:
                on_step(env, batch, t)
            if not active.any():
                break
            if t >= self.episode_limit:
                raise RuntimeError(f"envs {np.flatnonzero(active).tolist()} ran past episode_limit {self.episode_limit}")
            with torch.no_grad():
                actions = self.mac.select_actions(batch, t_ep=t, t_env=self.t_env, test_mode=test_mode)
            actions = actions.cpu().numpy()
            reward, terminated, info = env.step(actions)
            check_finite_reward(reward, t)
            true_terminal = terminated & ~info["truncated"]
            batch.update({"actions": actions, "reward": reward, "terminated": true_terminal, "filled": active}, ts=t)
            returns += np.where(active, reward, 0.0)
            lengths += active
            if "won" in info:
                won |= active & info["won"]
            for name, increment in info.get("episode_stats", {}).items():
                total = episode_stats.get(name)
                if total is None:
                    total = episode_stats[name] = np.zeros(n_envs)
                # only the steps each env took: an ended env's entry is not trusted to be 0
                total += np.where(active, increment, 0.0)
            if not test_mode:
                self.t_env += int(active.sum())
            active &= ~terminated
            t += 1
        self._log(returns, lengths, won if "won" in info else None, episode_stats, test_mode)
        if not test_mode:
            self.episode += n_envs
        return batch

    def _log(self, returns: np.ndarray, lengths: np.ndarray, won: np.ndarray | None,
             episode_stats: dict[str, np.ndarray], test_mode: bool) -> None:
        """Log one call's episodes: ``returns``, ``lengths``, ``won`` (or None) and each
        ``episode_stats`` entry are ``[n_envs]`` per-episode values. Test mode logs them at once;
        training extends ``train_stats`` and logs their means every ``runner_log_interval``."""
        clash = set(episode_stats) & set(RUNNER_STATS)
        if clash:
            raise ValueError(f"episode_stats names {sorted(clash)} clash with the runner's own stats "
                             f"{list(RUNNER_STATS)}")
        if test_mode:
            self.logger.log_stat("test_return_mean", returns.mean(), self.t_env)
            self.logger.log_stat("test_return_std", returns.std(), self.t_env)
            self.logger.log_stat("test_ep_length_mean", lengths.mean(), self.t_env)
            if won is not None:
                self.logger.log_stat("test_won_mean", won.mean(), self.t_env)
            for name, totals in episode_stats.items():
                self.logger.log_stat(f"test_{name}_mean", totals.mean(), self.t_env)
            return
        self.train_stats["return"].extend(returns.tolist())
        self.train_stats["ep_length"].extend(lengths.tolist())
        if won is not None:
            self.train_stats["won"].extend(won.tolist())
        for name, totals in episode_stats.items():
            # setdefault: a checkpoint from before the env reported it has no such key
            self.train_stats.setdefault(name, []).extend(totals.tolist())
        if self.t_env - self.log_train_stats_t >= self.args.runner_log_interval:
            stats = self.train_stats
            self.logger.log_stat("return_mean", np.mean(stats["return"]), self.t_env)
            self.logger.log_stat("return_std", np.std(stats["return"]), self.t_env)
            self.logger.log_stat("ep_length_mean", np.mean(stats["ep_length"]), self.t_env)
            if stats["won"]:
                self.logger.log_stat("won_mean", np.mean(stats["won"]), self.t_env)
            for name, values in stats.items():
                # A mean over only part of the interval's episodes (the first interval resumed
                # from a checkpoint without the stat) is not logged rather than mislabelled.
                if name not in RUNNER_STATS and values and len(values) == len(stats["return"]):
                    self.logger.log_stat(f"{name}_mean", np.mean(values), self.t_env)
            self.logger.log_stat("epsilon", self.mac.action_selector.epsilon, self.t_env)
            self.train_stats = {key: [] for key in stats}
            self.log_train_stats_t = self.t_env

    def state_dict(self) -> dict:
        """Counters, pending train stats and the reset-seed generators (they seed every env)."""
        return {
            "t_env": self.t_env,
            "episode": self.episode,
            "train_stats": {k: list(v) for k, v in self.train_stats.items()},
            "log_train_stats_t": self.log_train_stats_t,
            "rng": {mode: rng.bit_generator.state for mode, rng in self.rng.items()},
        }

    def load_state_dict(self, state: dict) -> None:
        self.t_env = state["t_env"]
        self.episode = state["episode"]
        self.train_stats = {k: list(v) for k, v in state["train_stats"].items()}
        self.log_train_stats_t = state["log_train_stats_t"]
        for mode, rng_state in state["rng"].items():
            self.rng[mode].bit_generator.state = rng_state

    def close_env(self) -> None:
        self.env.close()
        self.test_env.close()


def check_finite(obs: np.ndarray, state: np.ndarray, t: int) -> None:
    """Stop at the source when an env emits NaN/inf: ``obs [B, N, obs]``, ``state [B, S]``."""
    if not np.isfinite(obs).all():
        env, agent = np.argwhere(~np.isfinite(obs).all(-1))[0]
        raise ValueError(f"env {env}, agent {agent}: non-finite observation at step {t}: {obs[env, agent].tolist()}")
    if not np.isfinite(state).all():
        env = np.argwhere(~np.isfinite(state).all(-1))[0][0]
        raise ValueError(f"env {env}: non-finite state at step {t}")


def check_finite_reward(reward: np.ndarray, t: int) -> None:
    """Stop at the source when an env's reward ``[B]`` for step ``t`` is NaN/inf (also that of an
    ended env: the buffer stores it, and a mask multiplies NaN into the loss, never out)."""
    if not np.isfinite(reward).all():
        env = np.flatnonzero(~np.isfinite(reward))[0]
        raise ValueError(f"env {env}: non-finite reward at step {t}: {reward[env]}")
