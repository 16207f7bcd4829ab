"""Build one training run from the config and drive it: collect, train, test, log, save."""
from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import torch

from components.episode_buffer import ReplayBuffer
from components.transforms import OneHot
from controllers import REGISTRY as mac_registry
from learners import REGISTRY as learner_registry
from runners import REGISTRY as runner_registry
from utils.checkpoint import CheckpointError
from utils.logging import Logger, get_console_logger
from utils.timing import format_seconds, time_left


def env_label(config: dict[str, Any]) -> str:
    """``smax_3m`` for SMAX on 3m, else the env name: the results folder of a run."""
    map_name = config["env_args"].get("map_name")
    return f"{config['env']}_{map_name}" if map_name else config["env"]


def build_scheme(env_info: dict[str, Any], extra: dict[str, dict]) -> tuple[dict, dict, dict]:
    """The EpisodeBatch fields every run stores (plus the controller's ``extra`` fields)."""
    scheme = {
        "state": {"vshape": (env_info["state_shape"],)},
        "obs": {"vshape": (env_info["obs_shape"],), "group": "agents"},
        "actions": {"vshape": (1,), "group": "agents", "dtype": torch.long},
        "avail_actions": {"vshape": (env_info["n_actions"],), "group": "agents", "dtype": torch.uint8},
        "reward": {"vshape": (1,)},
        "terminated": {"vshape": (1,), "dtype": torch.uint8},
        **extra,
    }
    groups = {"agents": env_info["n_agents"]}
    preprocess = {"actions": ("actions_onehot", [OneHot(out_dim=env_info["n_actions"])])}
    return scheme, groups, preprocess


def checkpoint_dir(path: str, load_step: int) -> Path:
    """The ``<t_env>`` sub-directory of ``path`` to load: the newest for ``load_step`` 0,
    else the one closest to ``load_step``."""
    root = Path(path)
    if not root.is_dir():
        raise CheckpointError(f"checkpoint_path does not exist or is not a directory: {root}")
    steps = sorted(int(p.name) for p in root.iterdir() if p.is_dir() and p.name.isdigit())
    if not steps:
        raise CheckpointError(f"checkpoint_path {root} holds no <t_env> checkpoint directories")
    step = max(steps) if load_step == 0 else min(steps, key=lambda s: abs(s - load_step))
    return root / str(step)


def run(sacred_run, config: dict[str, Any]) -> dict[str, float]:
    """Train (or, with ``evaluate``, only test) as configured; returns the last test stats."""
    console = get_console_logger()
    torch.set_num_threads(config["torch_threads"])
    device = torch.device("cuda" if config["use_cuda"] and torch.cuda.is_available() else "cpu")
    token = f"{config['name']}_{env_label(config)}_seed{config['seed']}_{datetime.now():%Y-%m-%d_%H-%M-%S}"
    results = Path(config["local_results_path"])

    logger = Logger(console)
    logger.setup_sacred(sacred_run)
    if config["use_tensorboard"]:
        logger.setup_tb(results / "tb_logs" / token)

    args = SimpleNamespace(**config)
    runner = runner_registry[args.runner](args, logger)
    env_info = runner.get_env_info()
    args = SimpleNamespace(**config, **{k: env_info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape", "episode_limit")})
    mac_cls = mac_registry[args.mac]
    scheme, groups, preprocess = build_scheme(env_info, mac_cls.extra_scheme)
    mac = mac_cls(scheme, groups, args)
    buffer = ReplayBuffer(scheme, groups, args.buffer_size, env_info["episode_limit"] + 1,
                          preprocess=preprocess, device="cpu", seed=args.seed)
    runner.setup(buffer.scheme, groups, preprocess, mac, device)
    learner = learner_registry[args.learner](mac, buffer.scheme, logger, args)
    learner.to(device)
    console.info(f"run {token}: {env_label(config)} with {args.name}; env info {env_info}")

    if args.checkpoint_path:
        path = checkpoint_dir(args.checkpoint_path, args.load_step)
        learner.load_models(path)
        runner.t_env = int(path.name)
        console.info(f"loaded checkpoint {path}")
    try:
        if args.evaluate:
            return evaluate(runner, logger, console)
        return train(args, runner, buffer, learner, logger, console, results / "models" / token, device)
    finally:
        runner.close_env()
        logger.close()


def evaluate(runner, logger: Logger, console) -> dict[str, float]:
    """Run ``test_nepisode`` greedy episodes once, log and print their stats."""
    runner.run(test_mode=True)
    stats = {key: values[-1][1] for key, values in logger.recent.items()}
    logger.print_recent_stats(f"evaluation at t_env {runner.t_env}")
    return stats


def train(args, runner, buffer, learner, logger: Logger, console, models_dir: Path, device) -> dict[str, float]:
    """The training loop: collect ``batch_size_run`` episodes, then ``updates_per_train``
    gradient updates per ``train_every`` env transitions collected; test, log, save."""
    start = time.time()
    t_start = runner.t_env
    last_test = last_log = -args.test_interval - 1
    last_save = runner.t_env
    steps_to_train = 0
    collect_s = train_s = 0.0
    last_test_stats: dict[str, float] = {}
    console.info(f"training for {args.t_max} env steps")
    while runner.t_env < args.t_max:
        tick = time.time()
        t_before = runner.t_env
        batch = runner.run(test_mode=False)
        buffer.insert_episode_batch(batch)
        steps_to_train += runner.t_env - t_before
        tock = time.time()
        collect_s += tock - tick
        while steps_to_train >= args.train_every:
            steps_to_train -= args.train_every
            if not buffer.can_sample(args.batch_size):
                continue
            for _ in range(args.updates_per_train):
                sample = buffer.sample(args.batch_size)
                sample = sample.truncate(sample.max_t_filled()).to(device)
                learner.train(sample, runner.t_env, runner.episode)
        train_s += time.time() - tock

        if runner.t_env - last_test >= args.test_interval:
            last_test = runner.t_env
            last_test_stats = run_test(runner, logger)
        if args.save_model and runner.t_env - last_save >= args.save_model_interval:
            last_save = runner.t_env
            save_checkpoint(learner, models_dir, runner.t_env, console)
        if runner.t_env - last_log >= args.log_interval:
            elapsed = time.time() - start
            sps = (runner.t_env - t_start) / max(elapsed, 1e-9)
            logger.log_stat("env_steps_per_s", sps, runner.t_env)
            logger.log_stat("collect_seconds", collect_s, runner.t_env)
            logger.log_stat("train_seconds", train_s, runner.t_env)
            logger.log_stat("episode", runner.episode, runner.t_env)
            logger.print_recent_stats(
                f"t_env {runner.t_env} / {args.t_max} | {sps:.0f} env steps/s | "
                f"elapsed {format_seconds(elapsed)} | left {time_left(runner.t_env - t_start, args.t_max - t_start, elapsed)}"
            )
            last_log = runner.t_env
    last_test_stats = run_test(runner, logger)
    if args.save_model:
        save_checkpoint(learner, models_dir, runner.t_env, console)
    logger.print_recent_stats(f"finished: t_env {runner.t_env} in {time.time() - start:.0f} s")
    return last_test_stats


def run_test(runner, logger: Logger) -> dict[str, float]:
    """One greedy test phase; returns its stats by name."""
    runner.run(test_mode=True)
    return {key: values[-1][1] for key, values in logger.recent.items() if key.startswith("test_")}


def save_checkpoint(learner, models_dir: Path, t_env: int, console) -> None:
    path = models_dir / str(t_env)
    learner.save_models(path)
    console.info(f"saved checkpoint {path}")
