"""EpisodeRunner: steps a batch of envs in lock-step and writes one EpisodeBatch per call."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from components.episode_buffer import EpisodeBatch
from envs import REGISTRY as env_registry


class EpisodeRunner:
    """Runs ``batch_size_run`` training envs (and a ``test_nepisode``-wide greedy test env).

    ``run(test_mode)`` resets every env, then each step makes ONE batched controller call
    for all envs and agents, until every episode has ended; it returns an EpisodeBatch
    ``[B, episode_limit + 1]`` whose ``filled`` marks each env's transitions. ``t_env`` counts
    env transitions of training episodes. Reset seeds come from a generator seeded by ``seed``.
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
        self.train_stats: dict[str, list[float]] = {"return": [], "ep_length": [], "won": []}
        self.log_train_stats_t = -args.runner_log_interval - 1
        self.mac = None

    def setup(self, scheme: dict, groups: dict, preprocess: dict, mac, device: torch.device) -> None:
        self.scheme, self.groups, self.preprocess = scheme, groups, preprocess
        self.mac = mac
        self.device = device

    def get_env_info(self) -> dict:
        return self.env_info

    def run(self, test_mode: bool = False) -> EpisodeBatch:
        """Play one episode in every env (greedy in test mode) and log its returns."""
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
        t = 0
        while True:
            batch.update({"state": env.get_state(), "obs": env.get_obs(), "avail_actions": env.get_avail_actions()}, ts=t)
            if not active.any():
                break
            if t >= self.episode_limit:
                raise RuntimeError(f"envs {np.flatnonzero(active).tolist()} ran past episode_limit {self.episode_limit}")
            with torch.no_grad():
                actions = self.mac.select_actions(batch, t_ep=t, t_env=self.t_env, test_mode=test_mode)
            actions = actions.cpu().numpy()
            reward, terminated, info = env.step(actions)
            true_terminal = terminated & ~info["truncated"]
            batch.update({"actions": actions, "reward": reward, "terminated": true_terminal, "filled": active}, ts=t)
            returns += np.where(active, reward, 0.0)
            lengths += active
            if "won" in info:
                won |= active & info["won"]
            if not test_mode:
                self.t_env += int(active.sum())
            active &= ~terminated
            t += 1
        self._log(returns, lengths, won if "won" in info else None, test_mode)
        if not test_mode:
            self.episode += n_envs
        return batch

    def _log(self, returns: np.ndarray, lengths: np.ndarray, won: np.ndarray | None, test_mode: bool) -> None:
        if test_mode:
            self.logger.log_stat("test_return_mean", returns.mean(), self.t_env)
            self.logger.log_stat("test_return_std", returns.std(), self.t_env)
            self.logger.log_stat("test_ep_length_mean", lengths.mean(), self.t_env)
            if won is not None:
                self.logger.log_stat("test_won_mean", won.mean(), self.t_env)
            return
        self.train_stats["return"].extend(returns.tolist())
        self.train_stats["ep_length"].extend(lengths.tolist())
        if won is not None:
            self.train_stats["won"].extend(won.tolist())
        if self.t_env - self.log_train_stats_t >= self.args.runner_log_interval:
            stats = self.train_stats
            self.logger.log_stat("return_mean", np.mean(stats["return"]), self.t_env)
            self.logger.log_stat("return_std", np.std(stats["return"]), self.t_env)
            self.logger.log_stat("ep_length_mean", np.mean(stats["ep_length"]), self.t_env)
            if stats["won"]:
                self.logger.log_stat("won_mean", np.mean(stats["won"]), self.t_env)
            self.logger.log_stat("epsilon", self.mac.action_selector.epsilon, self.t_env)
            self.train_stats = {key: [] for key in stats}
            self.log_train_stats_t = self.t_env

    def close_env(self) -> None:
        self.env.close()
        self.test_env.close()
