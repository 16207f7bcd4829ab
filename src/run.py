"""Build one training run from the config and drive it: collect, train, test, log, save, resume."""
from __future__ import annotations

import copy
import json
import os
import time
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch

from components import build_replay_buffer
from components.scheme import build_scheme
from components.episode_buffer import ReplayBuffer
from controllers import REGISTRY as mac_registry
from learners import REGISTRY as learner_registry
from learners.utils import NonFiniteLossError
from runners import REGISTRY as runner_registry
from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts, save_state_dicts, write_checkpoint_dir
from utils.background import BackgroundCall
from utils.logging import Logger, get_console_logger
from utils.preemption import Preempted, StopRequest
from utils.rng import global_rng_state, set_global_rng_state
from utils.run_lock import run_lock
from utils.sweep_env import node_info, token_from_env
from utils.timing import format_seconds, time_left

ENV_SIZES = ("n_agents", "n_actions", "obs_shape", "state_shape", "episode_limit")


def env_label(config: dict[str, Any]) -> str:
    """``smax_3m`` for SMAX on 3m, else the env name: the results folder of a run."""
    map_name = config["env_args"].get("map_name")
    return f"{config['env']}_{map_name}" if map_name else config["env"]


@dataclass
class LoopState:
    """The training loop's own counters (env steps), restored on resume."""

    last_test: int
    last_log: int
    last_save: int
    steps_to_train: int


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
        return Path(self.args.local_results_path) / "models" / self.token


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
    learner = learner_registry[args.learner](mac, buffer.scheme, logger, args)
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


def sync_acting(state: "Run") -> None:
    """Give the acting controller the learner's current weights (a no-op without overlap)."""
    acting, trained = state.runner.mac, state.learner.mac
    if acting is not trained:
        acting.agent.load_state_dict(trained.agent.state_dict())


def load_networks(state: Run, checkpoint_path: str, load_step: int) -> Path:
    """Load a checkpoint's networks (not its run state) and set t_env to its step."""
    path = find_checkpoint(checkpoint_path, load_step)
    state.learner.load_models(path)
    state.runner.t_env = int(path.name)
    state.loop.last_save = state.runner.t_env
    state.logger.console.info(f"loaded checkpoint {path}")
    return path


def run_token(config: dict[str, Any], sacred_run) -> str:
    """The run's name under models/, tb_logs/ and option_traces/: alg, env, seed, start time,
    and the sacred run id (``_p<pid>`` without sacred), so that runs of one sweep that start in
    the same second never share a directory (their sacred ids differ within their results path).
    A sweep fixes the token of each run it launches (utils/sweep_env.py), to find it again."""
    fixed = token_from_env()
    if fixed:
        return fixed
    run_id = getattr(sacred_run, "_id", None)
    suffix = f"r{run_id}" if run_id is not None else f"p{os.getpid()}"
    return f"{config['name']}_{env_label(config)}_seed{config['seed']}_{datetime.now():%Y-%m-%d_%H-%M-%S}_{suffix}"


def run(sacred_run, config: dict[str, Any]) -> dict[str, float]:
    """Train (or, with ``evaluate``, only test) as configured; returns the last test stats
    (and, after training, ``env_steps_per_s``, ``collect_seconds``, ``train_seconds``)."""
    console = get_console_logger()
    torch.set_num_threads(config["torch_threads"])
    resume_path = find_checkpoint(config["resume"]) if config["resume"] else None
    if resume_path is not None:
        token = resume_path.parent.name
    else:
        token = run_token(config, sacred_run)
    logger = Logger(console)
    logger.setup_sacred(sacred_run)
    if sacred_run is not None:  # benchmarks train without sacred
        sacred_run.info.update({"token": token, **node_info()})
    state = build_run(config, logger, token)
    runner = state.runner
    console.info(f"run {token}: {env_label(config)} with {config['name']}; env info {runner.get_env_info()}")

    if resume_path is not None:
        load_run_checkpoint(state, resume_path)
        sacred_run.info["resumed_from"] = str(resume_path)
        console.info(f"resumed {resume_path} at t_env {runner.t_env}")
    elif config["checkpoint_path"]:
        load_networks(state, config["checkpoint_path"], config["load_step"])
    if config["use_tensorboard"]:
        logger.setup_tb(Path(config["local_results_path"]) / "tb_logs" / token, purge_step=runner.t_env or None)
    try:
        if config["evaluate"]:
            return evaluate(runner, logger)
        if not config["save_model"]:
            return train(state)
        with run_lock(state.models_dir):
            return train(state)
    finally:
        runner.close_env()
        logger.close()


def evaluate(runner, logger: Logger) -> dict[str, float]:
    """Run ``test_nepisode`` greedy episodes once, log and print their stats."""
    stats = run_test(runner, logger)
    logger.print_recent_stats(f"evaluation at t_env {runner.t_env}")
    return stats


class NonFiniteParametersError(FloatingPointError):
    """A network parameter became NaN or infinite: the run fails rather than save or report it."""


def train(state: Run) -> dict[str, float]:
    """The training loop: collect ``batch_size_run`` episodes, then ``updates_per_train``
    gradient updates per ``train_every`` env transitions collected; test, log, then save (last,
    so that a checkpoint holds the state at the end of an iteration).

    After the loop the final checkpoint is written *before* the final test phase, so that it
    holds the same state as the end of that iteration in a run with a higher ``t_max`` (the
    test phase advances the test envs' seed generator). On SIGTERM / SIGINT / SIGHUP the current
    iteration ends, a checkpoint is written and Preempted raised (utils/preemption.py)."""
    with StopRequest() as stop:
        return train_loop(state, stop)


def train_loop(state: Run, stop: StopRequest) -> dict[str, float]:
    args, runner, logger, loop = state.args, state.runner, state.logger, state.loop
    console = logger.console
    start = time.time()
    t_start = runner.t_env
    timers = {"collect": 0.0, "train": 0.0}
    iteration = overlapped_iteration if args.overlap_acting else sequential_iteration
    console.info(f"training from t_env {runner.t_env} to {args.t_max}" + (" (acting overlapped with learning)"
                                                                          if args.overlap_acting else ""))
    while runner.t_env < args.t_max:
        iteration(state, timers)
        check_finite_parameters(state)

        if runner.t_env - loop.last_test >= args.test_interval:
            loop.last_test = runner.t_env
            sync_acting(state)
            run_test(runner, logger, state.token)
        if runner.t_env - loop.last_log >= args.log_interval:
            loop.last_log = runner.t_env
            elapsed = time.time() - start
            sps = (runner.t_env - t_start) / max(elapsed, 1e-9)
            logger.log_timing("env_steps_per_s", sps, runner.t_env)
            logger.log_timing("collect_seconds", timers["collect"], runner.t_env)
            logger.log_timing("train_seconds", timers["train"], runner.t_env)
            logger.log_stat("episode", runner.episode, runner.t_env)
            logger.print_recent_stats(
                f"t_env {runner.t_env} / {args.t_max} | {sps:.0f} env steps/s | "
                f"elapsed {format_seconds(elapsed)} | left {time_left(runner.t_env - t_start, args.t_max - t_start, elapsed)}"
            )
        if args.save_model and runner.t_env - loop.last_save >= args.save_model_interval:
            loop.last_save = runner.t_env
            save_run_checkpoint(state)
        if stop.signum is not None:
            raise Preempted(stop.signum, runner.t_env, str(save_final_checkpoint(state) or ""))
    save_final_checkpoint(state)
    sync_acting(state)
    last_test_stats = run_test(runner, logger, state.token)
    elapsed = time.time() - start
    logger.print_recent_stats(f"finished: t_env {runner.t_env} in {format_seconds(elapsed)}")
    console.info(final_test_line(last_test_stats, runner.t_env, args.test_nepisode))
    return {**last_test_stats, "env_steps_per_s": (runner.t_env - t_start) / max(elapsed, 1e-9),
            "collect_seconds": timers["collect"], "train_seconds": timers["train"]}


def final_test_line(stats: dict[str, float], t_env: int, episodes: int) -> str:
    """The run's last console line: the final greedy test's mean return (and win rate, where the env reports one)."""
    line = f"final greedy test ({episodes} episodes) at t_env {t_env}: return {stats['test_return_mean']:.2f}"
    if "test_won_mean" in stats:
        line += f", win rate {stats['test_won_mean']:.2f}"
    return line


def collect(state: Run) -> None:
    """One rollout of the training envs into the replay buffer; its env steps become due for training."""
    t_before = state.runner.t_env
    state.buffer.insert_episode_batch(state.runner.run(test_mode=False))
    state.loop.steps_to_train += state.runner.t_env - t_before


def train_updates(state: Run, t_env: int, episode: int) -> None:
    """The updates due: ``updates_per_train`` for every ``train_every`` env steps collected and
    not yet trained on (none while the buffer cannot fill a batch), logged at ``t_env``."""
    args, buffer, loop = state.args, state.buffer, state.loop
    while loop.steps_to_train >= args.train_every:
        loop.steps_to_train -= args.train_every
        if not buffer.can_sample(args.batch_size):
            continue
        for _ in range(args.updates_per_train):
            sample = buffer.sample(args.batch_size).to(state.device)
            try:
                state.learner.train(sample, t_env, episode)
            except NonFiniteLossError as err:
                raise NonFiniteLossError(err.term, err.t_env, last_checkpoint_note(state)) from None


def sequential_iteration(state: Run, timers: dict[str, float]) -> None:
    """Collect a rollout, then make the updates due for it (the paper's cadence)."""
    tick = time.time()
    collect(state)
    tock = time.time()
    train_updates(state, state.runner.t_env, state.runner.episode)
    timers["collect"] += tock - tick
    timers["train"] += time.time() - tock


def overlapped_iteration(state: Run, timers: dict[str, float]) -> None:
    """Make the updates due for the previous phase's rollouts in a second thread while the runner
    collects the next ``train_every`` env steps (one training phase) with the weights of the
    iteration start, so each phase acts with the weights of one phase's updates earlier. The
    hand-over points are fixed (start: weights to the acting copy; join: the rollouts into the
    buffer), and the two sides share no RNG, buffer or weights in between, so a seed gives one
    result. torch and the numba env kernels release the GIL."""
    args, runner = state.args, state.runner
    sync_acting(state)
    worker = BackgroundCall(train_updates, state, runner.t_env, runner.episode)
    tick, t_before, batches = time.time(), runner.t_env, []
    while runner.t_env - t_before < args.train_every and runner.t_env < args.t_max:
        batches.append(runner.run(test_mode=False))
    timers["collect"] += time.time() - tick
    timers["train"] += worker.join()
    for batch in batches:
        state.buffer.insert_episode_batch(batch)
    state.loop.steps_to_train += runner.t_env - t_before


def run_test(runner, logger: Logger, token: str = "") -> dict[str, float]:
    """One greedy test phase; returns its stats by name.

    Logs the controller's own statistics of the test episodes as ``test_<key>`` (DIOMIX and LDSA:
    the option analytics) and, with ``option_trace_episodes`` > 0 and a run ``token``, lets it
    write the first test episodes to ``<local_results_path>/option_traces/<token>/<t_env>.csv``.
    """
    batch = runner.run(test_mode=True)
    info = runner.get_env_info()
    for key, value in runner.mac.test_stats(batch, info).items():
        logger.log_stat(f"test_{key}", value, runner.t_env)
    n_trace = runner.args.option_trace_episodes
    if token and n_trace > 0:
        path = Path(runner.args.local_results_path) / "option_traces" / token / f"{runner.t_env}.csv"
        runner.mac.write_test_trace(batch, path, n_trace, info)
    return {key: values[-1][1] for key, values in logger.recent.items() if key.startswith("test_")}


def check_finite_parameters(state: Run) -> None:
    """Raise NonFiniteParametersError naming the first non-finite network tensor (also when
    ``skip_nonfinite_updates`` kept every loss finite) and the last good checkpoint."""
    for name, module in state.learner.modules().items():
        for key, tensor in module.state_dict().items():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                raise NonFiniteParametersError(f"network tensor '{name}.{key}' is not finite at t_env "
                                               f"{state.runner.t_env}; {last_checkpoint_note(state)}")


def save_final_checkpoint(state: Run) -> Path | None:
    """The checkpoint at the end of training or on a stop signal, unless this iteration already
    wrote it; ``loop.last_save`` stays, so a resumed run saves when the uninterrupted one does."""
    if not state.args.save_model:
        return None
    if state.saved_at == state.runner.t_env:
        return state.models_dir / str(state.saved_at)
    return save_run_checkpoint(state)


def save_run_checkpoint(state: Run) -> Path:
    """Write ``results/models/<token>/<t_env>/`` atomically: ``learner.pt`` (networks, targets,
    optimiser), ``state.pt`` (counters, replay buffer, RNG states) and ``config.json``; never
    for non-finite networks (NonFiniteParametersError)."""
    check_finite_parameters(state)

    def write(directory: Path) -> None:
        state.learner.save_models(directory)
        save_state_dicts({
            "t_env": state.runner.t_env,
            "runner": state.runner.state_dict(),
            "buffer": state.buffer.state_dict() if state.args.save_buffer else None,
            "loop": asdict(state.loop),
            "rng": global_rng_state(),
            "acting_rng": None if state.runner.mac.torch_rng is None else state.runner.mac.torch_rng.get_state(),
        }, directory / "state.pt")
        config = {k: v for k, v in vars(state.args).items() if k not in ENV_SIZES}
        (directory / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True))

    path = write_checkpoint_dir(state.models_dir, state.runner.t_env, write, state.args.keep_checkpoints)
    state.saved_at = state.runner.t_env
    state.logger.console.info(f"saved checkpoint {path}")
    return path


def load_run_checkpoint(state: Run, path: Path) -> None:
    """Restore everything ``save_run_checkpoint`` wrote; RNGs last, after every module exists."""
    state.learner.load_models(path)
    saved = load_state_dicts(path / "state.pt", {})
    state.runner.load_state_dict(saved["runner"])
    if saved["buffer"] is not None:
        state.buffer.load_state_dict(saved["buffer"])
    state.loop = LoopState(**saved["loop"])
    state.saved_at = state.runner.t_env
    set_global_rng_state(saved["rng"])
    if state.runner.mac.torch_rng is not None:
        state.runner.mac.torch_rng.set_state(saved["acting_rng"])


def last_checkpoint_note(state: Run) -> str:
    try:
        return f"last good checkpoint: {find_checkpoint(state.models_dir)}"
    except CheckpointError:
        return "no checkpoint was saved before"
