"""The sacred entry of one training run and its loop: collect, train, test, log, save, resume.

The run itself (its parts, names and checkpoints) is built and restored by the runs/ library."""
from __future__ import annotations

import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import torch

from learners.utils import NonFiniteLossError
from runs.builder import Run, build_run, sync_acting
from runs.checkpoints import (check_finite_parameters, judge_update, last_checkpoint_note, load_networks,
                              load_run_checkpoint, save_run_checkpoint, supersede_newer_checkpoints, takes_run_lock)
from runs.layout import ResultsFolder
from runs.lock import run_lock
from runs.names import env_label, run_token
from runs.preemption import Preempted, StopRequest
from sweeps.env import node_info
from utils.background import BackgroundCall
from utils.checkpoint import find_checkpoint
from utils.logging import Logger, get_console_logger
from utils.timing import ProgressClock, format_seconds


def run(sacred_run, config: dict[str, Any]) -> dict[str, float]:
    """Train (or, with ``evaluate``, only test) as configured; returns the last test stats
    (and, after training, ``env_steps_per_s``, ``collect_seconds``, ``train_seconds``).

    A run that takes its lock (runs/checkpoints.takes_run_lock) holds it from before it loads a
    checkpoint to its end; main.py took it already where the token was known before sacred started."""
    console = get_console_logger()
    torch.set_num_threads(config["torch_threads"])
    resume_path = find_checkpoint(config["resume"]) if config["resume"] else None
    if resume_path is not None:
        token = resume_path.parent.name
    else:
        token = run_token(config, sacred_run)
    logger = Logger(console, config["console_metrics"])
    logger.setup_sacred(sacred_run)
    if sacred_run is not None:  # benchmarks train without sacred
        sacred_run.info.update({"token": token, **node_info()})
    job = build_run(config, logger, token)
    runner = job.runner
    console.info(f"run {token}: {env_label(config)} with {config['name']}; env info {runner.get_env_info()}")
    try:
        with run_lock(job.models_dir) if takes_run_lock(config) else nullcontext():
            if resume_path is not None:
                load_run_checkpoint(job, resume_path)
                if not config["evaluate"]:  # training goes on from this step: one lineage
                    supersede_newer_checkpoints(job, int(resume_path.name))
                sacred_run.info["resumed_from"] = str(resume_path)
                console.info(f"resumed {resume_path} at t_env {runner.t_env}")
            elif config["checkpoint_path"]:
                load_networks(job, config["checkpoint_path"], config["load_step"])
            if config["use_tensorboard"]:
                logger.setup_tb(ResultsFolder(config["local_results_path"]).tb_dir(token),
                                purge_step=runner.t_env or None)
            return evaluate(runner, logger, token) if config["evaluate"] else train(job)
    finally:
        runner.close_env()
        logger.close()


def evaluate(runner, logger: Logger, token: str) -> dict[str, float]:
    """Run ``test_nepisode`` greedy episodes once, log and print their stats; with
    ``option_trace_episodes`` > 0 the traces go to ``option_traces/<token>/<loaded step>.csv``."""
    stats = run_test(runner, logger, token)
    logger.print_recent_stats(f"evaluation at t_env {runner.t_env}")
    return stats


def train(job: Run) -> dict[str, float]:
    """The training loop: collect ``batch_size_run`` episodes, then ``updates_per_train``
    gradient updates per ``train_every`` env transitions collected; test, log, then save (last,
    so that a checkpoint holds the state at the end of an iteration).

    After the loop the final checkpoint is written *before* the final test phase, so that it
    holds the same state as the end of that iteration in a run with a higher ``t_max`` (the
    test phase advances the test envs' seed generator). On SIGTERM / SIGINT / SIGHUP the current
    iteration ends, a checkpoint is written and Preempted raised; a second signal aborts while the
    iteration runs, not once its checkpoint has begun (runs/preemption.py)."""
    with StopRequest() as stop:
        return train_loop(job, stop)


def train_loop(job: Run, stop: StopRequest) -> dict[str, float]:
    """``train``'s loop under the signal handling of ``stop``; every ``log_interval`` env steps a
    console block (``console_metrics``) headed by the steady rate and time left (``ProgressClock``)."""
    args, runner, logger, loop = job.args, job.runner, job.logger, job.loop
    console = logger.console
    start = time.time()
    t_start = runner.t_env
    clock = ProgressClock(t_start, args.t_max, start)
    timers = {"collect": 0.0, "train": 0.0}
    iteration = overlapped_iteration if args.overlap_acting else sequential_iteration
    console.info(f"training from t_env {runner.t_env} to {args.t_max}" + (" (acting overlapped with learning)"
                                                                          if args.overlap_acting else ""))
    while runner.t_env < args.t_max:
        iteration(job, timers)
        check_finite_parameters(job)

        if runner.t_env - loop.last_test >= args.test_interval:
            loop.last_test = runner.t_env
            sync_acting(job)
            run_test(runner, logger, job.token)
        if runner.t_env - loop.last_log >= args.log_interval:
            loop.last_log = runner.t_env
            now = time.time()
            elapsed = now - start
            logger.log_timing("env_steps_per_s", (runner.t_env - t_start) / max(elapsed, 1e-9), runner.t_env)
            logger.log_timing("collect_seconds", timers["collect"], runner.t_env)
            logger.log_timing("train_seconds", timers["train"], runner.t_env)
            logger.log_stat("episode", runner.episode, runner.t_env)
            rate, left = clock.tick(runner.t_env, now)
            logger.print_recent_stats(f"t_env {runner.t_env} / {args.t_max} | {rate:.0f} env steps/s | "
                                      f"elapsed {format_seconds(elapsed)} | left {left}")
        if stop.signum is not None:
            stop.commit()  # this iteration's checkpoint is the stop's: a second signal no longer aborts
        if args.save_model and runner.t_env - loop.last_save >= args.save_model_interval:
            loop.last_save = runner.t_env
            save_run_checkpoint(job)
        if stop.signum is not None:
            stop.commit()  # also when the first signal came during the periodic save above
            raise Preempted(stop.signum, runner.t_env, str(save_final_checkpoint(job) or ""))
    save_final_checkpoint(job)
    sync_acting(job)
    last_test_stats = run_test(runner, logger, job.token)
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


def collect(job: Run) -> None:
    """One rollout of the training envs into the replay buffer; its env steps become due for training."""
    t_before = job.runner.t_env
    job.buffer.insert_episode_batch(job.runner.run(test_mode=False))
    job.loop.steps_to_train += job.runner.t_env - t_before


def train_updates(job: Run, t_env: int) -> None:
    """The updates due: ``updates_per_train`` for every ``train_every`` env steps collected and
    not yet trained on (none while the buffer cannot fill a batch), logged at ``t_env``; each is
    judged (runs/checkpoints.judge_update): the last one's verdict is a checkpoint's health, and too
    many skipped in a row fail the run."""
    args, buffer, loop = job.args, job.buffer, job.loop
    while loop.steps_to_train >= args.train_every:
        loop.steps_to_train -= args.train_every
        if not buffer.can_sample(args.batch_size):
            continue
        for _ in range(args.updates_per_train):
            sample = buffer.sample(args.batch_size).to(job.device)
            try:
                stats = job.learner.train(sample, t_env)
            except NonFiniteLossError as err:
                raise NonFiniteLossError(err.term, err.t_env, last_checkpoint_note(job)) from None
            judge_update(job, stats, t_env)


def sequential_iteration(job: Run, timers: dict[str, float]) -> None:
    """Collect a rollout, then make the updates due for it (the paper's cadence)."""
    tick = time.time()
    collect(job)
    tock = time.time()
    train_updates(job, job.runner.t_env)
    timers["collect"] += tock - tick
    timers["train"] += time.time() - tock


def overlapped_iteration(job: Run, timers: dict[str, float]) -> None:
    """Make the updates due for the previous phase's rollouts in a second thread while the runner
    collects the next ``train_every`` env steps (one training phase) with the weights of the
    iteration start, so each phase acts with the weights of one phase's updates earlier. The
    hand-over points are fixed (start: weights to the acting copy; join: the rollouts into the
    buffer), and the two sides share no RNG, buffer or weights in between, so a seed gives one
    result. torch and the numba env kernels release the GIL."""
    args, runner = job.args, job.runner
    sync_acting(job)
    worker = BackgroundCall(train_updates, job, runner.t_env)
    tick, t_before, batches = time.time(), runner.t_env, []
    while runner.t_env - t_before < args.train_every and runner.t_env < args.t_max:
        batches.append(runner.run(test_mode=False))
    timers["collect"] += time.time() - tick
    timers["train"] += worker.join()
    for batch in batches:
        job.buffer.insert_episode_batch(batch)
    job.loop.steps_to_train += runner.t_env - t_before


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
        path = ResultsFolder(runner.args.local_results_path).trace_file(token, runner.t_env)
        runner.mac.write_test_trace(batch, path, n_trace, info)
    return {key: values[-1][1] for key, values in logger.recent.items() if key.startswith("test_")}


def save_final_checkpoint(job: Run) -> Path | None:
    """The checkpoint at the end of training or on a stop signal, unless this iteration already
    wrote it; ``loop.last_save`` stays, so a resumed run saves when the uninterrupted one does."""
    if not job.args.save_model:
        return None
    if job.saved_at == job.runner.t_env:
        return job.models_dir / str(job.saved_at)
    return save_run_checkpoint(job)
