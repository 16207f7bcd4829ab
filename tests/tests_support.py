"""Test helpers imported by name: a tiny deterministic env with known answers, an args builder,
and a logger that records. (Kept out of conftest.py: several conftest modules exist.)"""
from __future__ import annotations

from collections import defaultdict
from types import SimpleNamespace

import numpy as np
from envs.multiagentenv import MultiAgentEnv
from utils.config import CONFIG_DIR, load_yaml


class CountingEnv(MultiAgentEnv):
    """Env b lasts ``lengths[b]`` steps; reward = number of agents that chose action 1.

    Obs of agent i at step t: one-hot of t (length ``limit``) followed by one-hot of i; state =
    one-hot of t. Action 2 is unavailable to agent 0. Envs with ``truncate[b]`` end by the time
    limit (``truncated``), the others terminate.
    """

    def __init__(self, batch_size: int, lengths: list[int], truncate: list[bool], n_agents: int = 2, limit: int = 5):
        self.batch_size, self.n_agents, self.n_actions, self.episode_limit = batch_size, n_agents, 3, limit
        self.lengths = np.asarray(lengths)
        self.truncate = np.asarray(truncate)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.t = np.zeros(self.batch_size, dtype=np.int64)
        self.active = np.ones(self.batch_size, dtype=bool)

    def step(self, actions):
        actions = self.check_actions(actions, self.active)
        reward = np.where(self.active, (actions == 1).sum(1), 0).astype(np.float32)
        self.t += self.active
        ended = self.active & (self.t >= self.lengths)
        self.active &= ~ended
        return reward, ended, {"truncated": ended & self.truncate, "won": ended & ~self.truncate}

    def get_obs(self):
        obs = np.zeros((self.batch_size, self.n_agents, self.episode_limit + 1 + self.n_agents), np.float32)
        obs[np.arange(self.batch_size), :, self.t] = 1
        obs[:, np.arange(self.n_agents), self.episode_limit + 1 + np.arange(self.n_agents)] = 1
        return obs

    def get_state(self):
        state = np.zeros((self.batch_size, self.episode_limit + 1), np.float32)
        state[np.arange(self.batch_size), self.t] = 1
        return state

    def get_avail_actions(self):
        avail = np.ones((self.batch_size, self.n_agents, self.n_actions), np.uint8)
        avail[:, 0, 2] = 0
        return avail

    def get_env_info(self):
        return {"n_agents": self.n_agents, "n_actions": self.n_actions, "obs_shape": self.get_obs().shape[-1],
                "state_shape": self.get_state().shape[-1], "episode_limit": self.episode_limit}


def make_args(**overrides) -> SimpleNamespace:
    """The default config (config/default.yaml) with ``overrides``, as the learner sees it."""
    config = load_yaml(CONFIG_DIR / "default.yaml")
    config.update(overrides)
    return SimpleNamespace(**config)


def build_learner(info: dict, **settings):
    """``(learner, scheme, groups, preprocess)``: the ``mac`` and ``learner`` of the default config
    with ``settings`` (registry names), for an env of ``info``, logging to a RecordingLogger."""
    from controllers import REGISTRY as macs
    from learners import REGISTRY as learners
    from components.scheme import build_scheme

    args = make_args(**{k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")}, **settings)
    mac_cls = macs[args.mac]
    scheme, groups, preprocess = build_scheme(info, mac_cls.extra_scheme)
    mac = mac_cls(scheme, groups, args)
    return learners[args.learner](mac, RecordingLogger(), args), scheme, groups, preprocess


def completed_run_metrics(results, label: str, alg: str, keys) -> dict:
    """metrics.json of the one sacred run under ``results/sacred/<label>/<alg>/``, after checking
    that it COMPLETED and logged every one of ``keys`` without a NaN."""
    import json

    (run_dir,) = (p for p in (results / "sacred" / label / alg).iterdir() if p.name.isdigit())
    assert json.loads((run_dir / "run.json").read_text())["status"] == "COMPLETED"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    for key in keys:
        assert key in metrics, key
        assert all(v == v for v in metrics[key]["values"]), key  # no NaN
    return metrics


class RecordingLogger:
    """Logger stand-in that keeps every logged stat."""

    def __init__(self):
        self.stats = defaultdict(list)

    def log_stat(self, key: str, value: float, t: int) -> None:
        self.stats[key].append((t, float(value)))

    def values(self, key: str) -> list[float]:
        return [v for _, v in self.stats[key]]


TINY_INFO = {"n_agents": 2, "n_actions": 3, "obs_shape": 4, "state_shape": 5, "episode_limit": 3}


def random_batch(scheme, groups, preprocess, seed: int = 0, lengths=(3, 2), options: bool = False):
    """Episodes of ``lengths`` in a TINY_INFO-sized EpisodeBatch, random obs / states / actions /
    rewards (and random ``options`` in [0, 3) if asked), every action available."""
    from components.episode_buffer import EpisodeBatch

    rng = np.random.default_rng(seed)
    n, limit = len(lengths), TINY_INFO["episode_limit"]
    batch = EpisodeBatch(scheme, groups, n, limit + 1, preprocess=preprocess)
    for t in range(limit + 1):
        batch.update({"obs": rng.normal(size=(n, 2, 4)), "state": rng.normal(size=(n, 5)),
                      "avail_actions": np.ones((n, 2, 3))}, ts=t)
        if t < limit:
            step = {"actions": rng.integers(0, 3, size=(n, 2)), "reward": rng.normal(size=n),
                    "terminated": np.array([t == k - 1 for k in lengths]), "filled": np.array([t < k for k in lengths])}
            if options:
                step["options"] = rng.integers(0, 3, size=(n, 2))
            batch.update(step, ts=t)
    return batch


def assert_same_networks(learner, other) -> None:
    """Every tensor of every module of two learners is equal (a checkpoint round trip)."""
    import torch

    for name, module in learner.modules().items():
        for key, value in module.state_dict().items():
            assert torch.equal(value, other.modules()[name].state_dict()[key]), (name, key)
