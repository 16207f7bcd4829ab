"""Checks made before a run starts, so that bad input stops it with exit 2 and writes nothing:
registry names and their fit, env_args, the replay buffer and the networks against the memory available, that a
gradient update can happen within t_max, use_cuda and torch_threads against this host, checkpoints against
the model, and the results folders (not a file or a dangling symlink, writable).
Used by main.py and the tools."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from runs.checkpoints import has_sweep_token
from runs.layout import ResultsFolder
from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts, read_checkpoint_config
from utils.config import ConfigError, merge_resume_config
from utils.logging import Logger, get_console_logger


def check_components(config: dict[str, Any]) -> None:
    """Every registry name in the config exists, and the env accepts its env_args."""
    from components import REGISTRY as buffers
    from components.action_selectors import REGISTRY as selectors
    from learners.compatibility import check_components_fit
    from controllers import REGISTRY as macs
    from envs import REGISTRY as envs
    from learners import REGISTRY as learners
    from modules.agents import REGISTRY as agents
    from modules.gru import GRU_IMPLS
    from modules.mixers import REGISTRY as mixers
    from runners import REGISTRY as runners

    for key, registry in (("env", envs), ("runner", runners), ("mac", macs), ("agent", agents),
                          ("action_selector", selectors), ("learner", learners), ("mixer", mixers),
                          ("buffer_unit", buffers), ("gru_impl", GRU_IMPLS)):
        if config[key] not in registry:
            raise ConfigError(f"config key '{key}': unknown value '{config[key]}' (valid: {', '.join(sorted(registry))})")
    try:
        check_components_fit(config["mac"], config["agent"], config["learner"])
        learners[config["learner"]].check_config(config)
    except ValueError as err:
        raise ConfigError(str(err)) from err
    try:
        env = envs[config["env"]](batch_size=1, **config["env_args"])
    except (TypeError, ValueError, KeyError) as err:
        raise ConfigError(f"env '{config['env']}' rejects env_args {config['env_args']}: {err}") from err
    env_info = env.get_env_info()
    env.close()
    check_buffer_fits(config, env_info, macs[config["mac"]].extra_scheme)
    check_model_fits(config, env_info)
    if not config["evaluate"]:
        check_can_train(config, env_info["episode_limit"])


def check_buffer_fits(config: dict[str, Any], env_info: dict[str, Any], extra_scheme: dict) -> None:
    """Refuse a replay buffer larger than the memory available now, before allocating it
    (torch allocates lazily, so an oversized buffer would otherwise die later, OOM-killed)."""
    from components import replay_row_length
    from components.episode_buffer import storage_bytes
    from components.scheme import build_scheme
    from utils.memory import available_memory_bytes

    try:
        scheme, groups, preprocess = build_scheme(env_info, extra_scheme, config["buffer_obs_dtype"])
    except ValueError as err:
        raise ConfigError(f"config key 'buffer_obs_dtype': {err} (env '{config['env']}')") from err
    needed = storage_bytes(scheme, groups, preprocess, config["buffer_size"],
                           replay_row_length(config, env_info["episode_limit"]))
    available = available_memory_bytes()
    if available is not None and needed > available:
        per_episode = needed / config["buffer_size"]
        raise ConfigError(
            f"config key 'buffer_size': {config['buffer_size']} {config['buffer_unit']}s need {needed / 2**30:.1f} GiB "
            f"({per_episode / 2**20:.1f} MiB each) but only {available / 2**30:.1f} GiB are available; "
            f"use buffer_size <= {int(available // per_episode)}"
        )


def least_parameter_count(config: dict[str, Any], env_info: dict[str, Any]) -> int:
    """A lower bound on the parameters of one copy of the agent network and the mixer: every agent
    (rnn, option_rnn, ldsa) has at least Linear(obs, H) -> GRU(H, H) -> a head of >= (H + 1) x n_actions
    weights and biases (its real input also holds the last action and agent id); a qmix mixer adds its four
    hypernetworks. Only a lower bound, so that check_model_fits never refuses a config that fits."""
    hidden, obs, actions = config["rnn_hidden_dim"], env_info["obs_shape"], env_info["n_actions"]
    agent = (obs * hidden + hidden) + 3 * (2 * hidden * hidden + 2 * hidden) + (hidden * actions + actions)
    if config["mixer"] != "qmix":
        return agent
    state, agents = env_info["state_shape"], env_info["n_agents"]
    embed, hyper = config["mixing_embed_dim"], config["hypernet_embed"]
    mixer = (state * hyper + hyper + hyper * embed * agents + embed * agents  # hyper_w1
             + state * embed + embed  # hyper_b1
             + state * hyper + hyper + hyper * embed + embed  # hyper_w2
             + state * embed + embed + embed + 1)  # hyper_b2
    return agent + mixer


def check_model_fits(config: dict[str, Any], env_info: dict[str, Any]) -> None:
    """Refuse networks whose float32 parameters cannot fit in the memory available now (e.g.
    rnn_hidden_dim=1000000: terabytes, which would fail only after sacred started). Counted:
    the online and target copies, built on the host, and on the CPU the optimiser's moments
    too (adam / adamw two, rmsprop one); gradients and activations are not, so it errs low."""
    from utils.memory import available_memory_bytes

    copies = 2 + (0 if config["use_cuda"] else 1 if config["optimizer"] == "rmsprop" else 2)
    needed = 4 * copies * least_parameter_count(config, env_info)
    available = available_memory_bytes()
    if available is not None and needed > available:
        raise ConfigError(
            f"config key 'rnn_hidden_dim' = {config['rnn_hidden_dim']} (with mixing_embed_dim "
            f"{config['mixing_embed_dim']}, hypernet_embed {config['hypernet_embed']}): the networks need at least "
            f"{needed / 2**30:.1f} GiB ({copies} float32 copies of their parameters) but only "
            f"{available / 2**30:.1f} GiB are available")


def most_env_steps(config: dict[str, Any], episode_limit: int) -> int:
    """The most env steps a run collects: run.train_loop starts a rollout while t_env < t_max, and
    a rollout adds at most batch_size_run * episode_limit."""
    return config["t_max"] - 1 + config["batch_size_run"] * episode_limit


def most_replay_rows(config: dict[str, Any], episode_limit: int) -> int:
    """An upper bound on the rows in the replay buffer at a run's last update, reached when every
    episode but those of the last rollout lasts one env step (the most episodes, so the most slots)."""
    n_envs = config["batch_size_run"]
    # a rollout adds >= n_envs env steps (one per episode) and starts below t_max
    rollouts = -(-config["t_max"] // n_envs)
    if config["buffer_unit"] != "chunk":
        return min(config["buffer_size"], rollouts * n_envs)
    # an episode of l steps adds l + 1 slots to its env's stream; a stream of S slots gives
    # (S - 1) // chunk_length chunks (consecutive chunks share a slot: ChunkReplayBuffer)
    slots = most_env_steps(config, episode_limit) + rollouts * n_envs
    return min(config["buffer_size"], (slots - n_envs) // config["chunk_length"])


def check_can_train(config: dict[str, Any], episode_limit: int) -> None:
    """Refuse a training run whose first rollout alone passes t_max, or that can never make a
    gradient update within t_max, even in the best case (most_env_steps, most_replay_rows): it
    would end COMPLETED with untrained networks. Warn when one rollout may run far past t_max."""
    if config["batch_size_run"] > config["t_max"]:
        # every episode takes at least one env step, and a rollout plays all batch_size_run of them
        raise ConfigError(f"config key 'batch_size_run' = {config['batch_size_run']} exceeds t_max {config['t_max']}: "
                          f"its first rollout alone would run to t_env >= {config['batch_size_run']}")
    steps = most_env_steps(config, episode_limit)
    if config["train_every"] > steps:
        raise ConfigError(f"config key 'train_every' = {config['train_every']} exceeds the {steps} env steps a run "
                          f"collects at most (t_max {config['t_max']} - 1 + batch_size_run {config['batch_size_run']} "
                          f"x episode_limit {episode_limit}): no gradient update could ever be made")
    rows = most_replay_rows(config, episode_limit)
    if rows < config["batch_size"]:
        unit = config["buffer_unit"]
        shape = f"chunks of chunk_length {config['chunk_length']} slots" if unit == "chunk" else "episodes"
        raise ConfigError(f"config key 'batch_size' = {config['batch_size']}: the replay buffer (buffer_size "
                          f"{config['buffer_size']} {shape}) holds at most {rows} {unit}s within t_max "
                          f"{config['t_max']} (batch_size_run {config['batch_size_run']} episodes per rollout): "
                          f"no gradient update could ever be made; raise t_max or lower batch_size")
    overshoot = config["batch_size_run"] * episode_limit
    if overshoot > config["t_max"]:
        get_console_logger().warning(
            f"one rollout (batch_size_run {config['batch_size_run']} x episode_limit {episode_limit} = {overshoot} env "
            f"steps at most) is longer than t_max {config['t_max']}: the run may end as late as t_env {steps}")


def check_checkpoints(config: dict[str, Any]) -> dict[str, Any]:
    """Resolve ``resume`` / ``checkpoint_path`` and check their files against the model before
    anything runs (a missing, corrupt, unsafe or mismatched checkpoint leaves no output); returns
    the config to run (for ``resume``, the checkpoint's own config with the allowed changes).

    A resumed run's ``checkpoint_path`` (it was warm-started from there) is provenance only:
    the resumed networks come from ``resume``, so that source need not exist any more. Its
    ``local_results_path`` is the folder that holds the checkpoint
    (runs/checkpoints.resumed_results_path), whatever the checkpoint or the command line says."""
    from runs.checkpoints import resumed_results_path

    if not config["resume"]:
        if config["checkpoint_path"]:
            check_fits_model(config, find_checkpoint(config["checkpoint_path"], config["load_step"]))
        return config
    path = find_checkpoint(config["resume"])
    saved = read_checkpoint_config(path)
    if not (path / "state.pt").is_file():
        raise CheckpointError(f"{path} is not a full-state checkpoint (state.pt is needed to resume)")
    results = resumed_results_path(config["resume"], path, config["local_results_path"])
    config = merge_resume_config({**config, "local_results_path": saved.get("local_results_path")}, saved,
                                 int(path.name))
    config["local_results_path"] = results
    load_state_dicts(path / "state.pt", {}, mmap=True)  # the run loads it once, later
    check_fits_model(config, path)
    return config


def check_fits_model(config: dict[str, Any], path: Path) -> None:
    """Load the checkpoint's networks into the networks this config builds (names the file of
    an unreadable checkpoint, the tensor of a mismatched one)."""
    from runs.builder import build_run

    job = build_run(config, Logger(get_console_logger()), "checkpoint_check")
    try:
        job.learner.load_models(path)
    finally:
        job.runner.close_env()


def usable_cpus() -> int | None:
    """The CPUs this process may run on (its affinity mask: a Slurm or taskset limit), else
    os.cpu_count(); None where neither is known."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count()


def check_host(config: dict[str, Any]) -> None:
    """Refuse ``use_cuda`` without a CUDA device (the run would train on the CPU while its config
    says use_cuda=True). Warn, not refuse, when ``torch_threads`` exceeds the usable CPUs:
    PyTorch still runs, only slower (oversubscribed threads), and the count may be meant for
    another machine (a sweep plans on one host and runs on others)."""
    import torch

    if config["use_cuda"] and not torch.cuda.is_available():
        raise ConfigError("config key 'use_cuda' = True but no CUDA device is available (torch.cuda.is_available() "
                          "is False); set use_cuda=False to train on the CPU")
    cpus = usable_cpus()
    if cpus is not None and config["torch_threads"] > cpus:
        get_console_logger().warning(
            f"config key 'torch_threads' = {config['torch_threads']} exceeds the {cpus} CPUs this process may use "
            f"(os.cpu_count() = {os.cpu_count()}): PyTorch will oversubscribe them and run slower")


def check_writable(config: dict[str, Any]) -> None:
    """Create the results folders this run writes to and write a probe file in each, so that a
    read-only folder or a full disk stops the run now, not at its first checkpoint hours later
    (or sacred, with a traceback, halfway through copying the sources)."""
    results = ResultsFolder(config["local_results_path"])
    folders = [results.root, results.sacred]
    # models/<token>/: its checkpoints, or a sweep's run lock without them (a resume's exists already)
    if not config["evaluate"] and (config["save_model"] or has_sweep_token()):
        folders.append(results.models)
    if config["use_tensorboard"]:
        folders.append(results.tb_logs)
    for folder in folders:
        blocker = not_a_folder(folder)
        if blocker:
            raise ConfigError(f"config key 'local_results_path': results folder {folder} cannot be created: {blocker}")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder) as probe:
                # a byte, not only an inode: a full disk still lets an empty file be created
                probe.write(b"\0")
                probe.flush()
        except OSError as err:
            raise ConfigError(f"results folder {folder} is not writable: {err.strerror or err}") from err


def not_a_folder(folder: Path) -> str | None:
    """What stands where ``folder`` or one of its ancestors must be a folder (a file, a dangling
    symlink, a special file), named with its path; None where mkdir can make it."""
    for path in (folder, *folder.parents):
        if path.is_symlink() and not path.exists():
            return f"{path} is a dangling symlink (to {os.readlink(path)})"
        if path.exists() and not path.is_dir():
            kind = "a file" if path.is_file() else "not a folder"
            return f"{path} is {kind}, not a folder"
    return None
