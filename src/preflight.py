"""Checks made before a run starts, so that bad input stops it with exit 2 and writes nothing:
registry names and their fit, env_args, the replay buffer against the memory available,
checkpoints against the model, and the results folders. Used by main.py and the tools."""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts, read_checkpoint_config
from utils.config import ConfigError, merge_resume_config


def check_components(config: dict[str, Any]) -> None:
    """Every registry name in the config exists, and the env accepts its env_args."""
    from components import REGISTRY as buffers
    from components.action_selectors import REGISTRY as selectors
    from learners.compatibility import check_components_fit
    from controllers import REGISTRY as macs
    from envs import REGISTRY as envs
    from learners import REGISTRY as learners
    from modules.agents import REGISTRY as agents
    from modules.mixers import REGISTRY as mixers
    from runners import REGISTRY as runners

    for key, registry in (("env", envs), ("runner", runners), ("mac", macs), ("agent", agents),
                          ("action_selector", selectors), ("learner", learners), ("mixer", mixers),
                          ("buffer_unit", buffers)):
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


def check_checkpoints(config: dict[str, Any]) -> dict[str, Any]:
    """Resolve ``resume`` / ``checkpoint_path`` and check their files against the model before
    anything runs (a missing, corrupt, unsafe or mismatched checkpoint leaves no output); returns
    the config to run (for ``resume``, the checkpoint's own config with the allowed changes).

    A resumed run's ``checkpoint_path`` (it was warm-started from there) is provenance only:
    the resumed networks come from ``resume``, so that source need not exist any more."""
    if not config["resume"]:
        if config["checkpoint_path"]:
            check_fits_model(config, find_checkpoint(config["checkpoint_path"], config["load_step"]))
        return config
    path = find_checkpoint(config["resume"])
    saved = read_checkpoint_config(path)
    if not (path / "state.pt").is_file():
        raise CheckpointError(f"{path} is not a full-state checkpoint (state.pt is needed to resume)")
    config = merge_resume_config(config, saved, int(path.name))
    load_state_dicts(path / "state.pt", {}, mmap=True)  # the run loads it once, later
    check_fits_model(config, path)
    return config


def check_fits_model(config: dict[str, Any], path: Path) -> None:
    """Load the checkpoint's networks into the networks this config builds (names the file of
    an unreadable checkpoint, the tensor of a mismatched one)."""
    from runs.builder import build_run
    from utils.logging import Logger, get_console_logger

    job = build_run(config, Logger(get_console_logger()), "checkpoint_check")
    try:
        job.learner.load_models(path)
    finally:
        job.runner.close_env()


def check_writable(config: dict[str, Any]) -> None:
    """Create the results folders this run writes to and write a probe file in each, so that a
    read-only folder or a full disk stops the run now, not at its first checkpoint hours later
    (or sacred, with a traceback, halfway through copying the sources)."""
    results = Path(config["local_results_path"])
    folders = [results, results / "sacred"]
    if config["save_model"] and not config["evaluate"]:
        folders.append(results / "models")
    if config["use_tensorboard"]:
        folders.append(results / "tb_logs")
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder) as probe:
                # a byte, not only an inode: a full disk still lets an empty file be created
                probe.write(b"\0")
                probe.flush()
        except OSError as err:
            raise ConfigError(f"results folder {folder} is not writable: {err.strerror or err}") from err
