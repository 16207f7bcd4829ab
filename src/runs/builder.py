"""A run's parts built from its config (env in the runner, scheme, buffer, controller, learner)
and the loop counters that belong to it."""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch

from components import build_replay_buffer
from components.episode_buffer import ReplayBuffer
from components.scheme import build_scheme
from controllers import REGISTRY as mac_registry
from learners import REGISTRY as learner_registry
from runners import REGISTRY as runner_registry
from runs.layout import ResultsFolder
from utils.logging import Logger

# The env's sizes, added to the config's args; a checkpoint's config.json leaves them out.
ENV_SIZES = ("n_agents", "n_actions", "obs_shape", "state_shape", "episode_limit")


@dataclass
class LoopState:
    """The training loop's own counters (env steps) and the verdict on its last gradient update,
    restored on resume."""

    last_test: int
    last_log: int
    last_save: int
    steps_to_train: int
    # why the last update leaves no state to resume from ("" when it does not: runs/checkpoints.update_problem);
    # a default, so that the loop state of a checkpoint written before it existed still loads
    update_problem: str = ""
    # the updates skipped in a row (skip_nonfinite_updates; runs/checkpoints.judge_update): a resume
    # goes on counting, so it fails at the update the uninterrupted run fails at
    skipped_in_a_row: int = 0


@dataclass
class Run:
    """Everything one run is made of; a checkpoint saves and restores all of it."""

    args: SimpleNamespace
    token: str
    runner: Any
    buffer: ReplayBuffer
    learner: Any
    logger: Logger
    loop: LoopState
    device: torch.device
    saved_at: int = -1  # t_env of the last checkpoint this process wrote

    @property
    def models_dir(self) -> Path:
        """Its checkpoints and its lock (runs/layout.py)."""
        return ResultsFolder(self.args.local_results_path).models_dir(self.token)


def build_run(config: dict[str, Any], logger: Logger, token: str) -> Run:
    """Build env (inside the runner), scheme, buffer, controller and learner from the config."""
    args = SimpleNamespace(**config)
    runner = runner_registry[args.runner](args, logger)
    env_info = runner.get_env_info()
    args = SimpleNamespace(**config, **{k: env_info[k] for k in ENV_SIZES})
    device = torch.device("cuda" if args.use_cuda and torch.cuda.is_available() else "cpu")
    mac_cls = mac_registry[args.mac]
    scheme, groups, preprocess = build_scheme(env_info, mac_cls.extra_scheme, args.buffer_obs_dtype)
    mac = mac_cls(scheme, groups, args)
    buffer = build_replay_buffer(args, scheme, groups, preprocess, env_info["episode_limit"])
    runner.setup(buffer.scheme, groups, preprocess, acting_controller(mac, args), device)
    learner = learner_registry[args.learner](mac, logger, args)
    learner.to(device)
    loop = LoopState(-args.test_interval - 1, -args.log_interval - 1, 0, 0)
    return Run(args, token, runner, buffer, learner, logger, loop, device)


def acting_controller(mac, args: SimpleNamespace):
    """The controller the runner acts with: the learner's own, or with ``overlap_acting`` a copy
    whose weights ``sync_acting`` refreshes and whose torch draws come from a generator of its own
    (seeded from ``seed``), so that the rollouts and the updates running beside them in another
    thread never draw from the same RNG."""
    if not args.overlap_acting:
        return mac
    acting = copy.deepcopy(mac)
    acting.torch_rng = torch.Generator().manual_seed(int(np.random.SeedSequence([args.seed, 1]).generate_state(1)[0]))
    return acting


def sync_acting(job: Run) -> None:
    """Give the acting controller the learner's current weights (a no-op without overlap)."""
    acting, trained = job.runner.mac, job.learner.mac
    if acting is not trained:
        acting.agent.load_state_dict(trained.agent.state_dict())
