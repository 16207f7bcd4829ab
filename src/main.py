"""Command line: ``python src/main.py --config=ALG --env-config=ENV [with key=value ...]``.

Merges config/default.yaml, config/envs/ENV.yaml, config/algs/ALG.yaml and the overrides,
validates the result (unknown keys, types, registry names, env_args) before anything runs,
then runs it as a sacred experiment observed at results/sacred/<env>/<alg>/<id>/.
"""
from __future__ import annotations

import json
import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts
from utils.config import ConfigError, build_config, merge_resume_config


def parse_argv(argv: list[str]) -> tuple[str, str, list[str]]:
    """Split argv into (alg config name, env config name, `with` overrides)."""
    names: dict[str, str] = {}
    overrides: list[str] = []
    rest = list(argv)
    while rest:
        arg = rest.pop(0)
        if arg == "with":
            overrides = rest
            break
        for flag in ("--config", "--env-config"):
            if arg.startswith(flag + "="):
                names[flag] = arg.split("=", 1)[1]
                break
            if arg == flag and rest:
                names[flag] = rest.pop(0)
                break
        else:
            raise ConfigError(f"unexpected argument '{arg}' (usage: --config=ALG --env-config=ENV [with key=value ...])")
    missing = [flag for flag in ("--config", "--env-config") if not names.get(flag)]
    if missing:
        raise ConfigError(f"missing {' and '.join(missing)} (usage: --config=ALG --env-config=ENV [with key=value ...])")
    return names["--config"], names["--env-config"], overrides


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
                          ("option_mixer", mixers), ("buffer_unit", buffers)):
        if key == "option_mixer" and not config[key]:
            continue
        if config[key] not in registry:
            raise ConfigError(f"config key '{key}': unknown value '{config[key]}' (valid: {', '.join(sorted(registry))})")
    try:
        check_components_fit(config["mac"], config["agent"], config["learner"])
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
    from run import build_scheme
    from utils.memory import available_memory_bytes

    try:
        scheme, groups, preprocess = build_scheme(env_info, extra_scheme, config["buffer_obs_dtype"])
    except ValueError as err:
        raise ConfigError(f"config key 'buffer_obs_dtype': {err}") from err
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
    anything runs (a missing, corrupt or mismatched checkpoint leaves no output); returns the
    config to run (for ``resume``, the checkpoint's own config with the allowed changes)."""
    if config["checkpoint_path"]:
        check_fits_model(config, find_checkpoint(config["checkpoint_path"], config["load_step"]))
    if not config["resume"]:
        return config
    path = find_checkpoint(config["resume"])
    saved_path = path / "config.json"
    if not (path / "state.pt").is_file() or not saved_path.is_file():
        raise CheckpointError(f"{path} is not a full-state checkpoint (state.pt and config.json are needed to resume)")
    load_state_dicts(path / "state.pt", {})
    try:
        saved = json.loads(saved_path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise CheckpointError(f"cannot read {saved_path}: {err}") from err
    config = merge_resume_config(config, saved, int(path.name))
    check_fits_model(config, path)
    return config


def check_fits_model(config: dict[str, Any], path: Path) -> None:
    """Load the checkpoint's networks into the networks this config builds (names the file of
    an unreadable checkpoint, the tensor of a mismatched one)."""
    from run import build_run
    from utils.logging import Logger, get_console_logger

    state = build_run(config, Logger(get_console_logger()), "checkpoint_check")
    try:
        state.learner.load_models(path)
    finally:
        state.runner.close_env()


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def main(argv: list[str]) -> int:
    try:
        alg, env, overrides = parse_argv(argv)
        config = build_config(alg, env, overrides)
        check_components(config)
        config = check_checkpoints(config)
    except (ConfigError, CheckpointError) as err:
        print(f"config error: {err}", file=sys.stderr)
        return 2

    from sacred import SETTINGS, Experiment
    from sacred.observers import FileStorageObserver
    from sacred.utils import apply_backspaces_and_linefeeds

    from run import env_label, run

    SETTINGS.CAPTURE_MODE = "sys"
    SETTINGS.CONFIG.READ_ONLY_CONFIG = False
    experiment = Experiment("diomix", save_git_info=False)
    experiment.captured_out_filter = apply_backspaces_and_linefeeds
    experiment.add_config(config)
    sacred_dir = Path(config["local_results_path"]) / "sacred" / env_label(config) / config["name"]
    experiment.observers.append(FileStorageObserver(str(sacred_dir)))

    @experiment.main
    def sacred_main(_run):
        seed_everything(config["seed"])
        return run(_run, config)

    try:
        experiment.run()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        print(f"run failed: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
