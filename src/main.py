"""Command line: ``python src/main.py --config=ALG --env-config=ENV [with key=value ...]``.

Merges config/default.yaml, config/envs/ENV.yaml, config/algs/ALG.yaml and the overrides,
validates the result (unknown keys, types, registry names, env_args) before anything runs,
then runs it as a sacred experiment observed at results/sacred/<env>/<alg>/<id>/.
"""
from __future__ import annotations

import json
import os
import random
import sys
import tempfile
import warnings
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import torch

# sacred 0.8.7 imports pkg_resources, whose deprecation warning would be the first line of every run
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)

from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts, read_checkpoint_config
from utils.config import ConfigError, build_config, merge_resume_config
from utils.preemption import EXIT_PREEMPTED, Aborted, Preempted, StopRequest
from utils import sweep_env
from utils.run_lock import run_lock

# Exit statuses (docs/lifecycle.md): 0 completed, 1 the run failed (sacred FAILED), 2 bad input
# (nothing written), EXIT_PREEMPTED (75) stopped by a signal after writing a checkpoint,
# 128 + N aborted by signal N without a checkpoint (a second signal, or one outside the training
# loop: 130 is Ctrl-C).
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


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
    load_state_dicts(path / "state.pt", {})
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


def check_writable(config: dict[str, Any]) -> None:
    """Create the results folders this run writes to and a probe file in each, so that a
    read-only folder stops the run now, not at its first checkpoint hours later."""
    results = Path(config["local_results_path"])
    folders = [results, results / "sacred"]
    if config["save_model"] and not config["evaluate"]:
        folders.append(results / "models")
    if config["use_tensorboard"]:
        folders.append(results / "tb_logs")
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as err:
            raise ConfigError(f"results folder {folder} is not writable: {err.strerror or err}") from err


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def main(argv: list[str]) -> int:
    """Check the command line, its config and checkpoints, then run it; returns the exit status."""
    try:
        alg, env, overrides = parse_argv(argv)
        config = build_config(alg, env, overrides)
        check_components(config)
        config = check_checkpoints(config)
        check_writable(config)
    except (ConfigError, CheckpointError) as err:
        print(f"config error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with ExitStack() as stack:
        if config["resume"] and not config["evaluate"]:
            try:  # before sacred starts: a refused second writer leaves no record
                stack.enter_context(run_lock(find_checkpoint(config["resume"]).parent))
            except CheckpointError as err:
                print(f"config error: {err}", file=sys.stderr)
                return EXIT_BAD_INPUT
        return run_experiment(config)


def atomic_file_observer(directory: Path):
    """sacred's FileStorageObserver, writing each JSON record (run.json, metrics.json, ...) to a
    temporary file renamed over the old one: a full disk leaves the previous record whole,
    never one cut mid-write."""
    from sacred.observers import FileStorageObserver

    class AtomicFileStorageObserver(FileStorageObserver):
        def save_json(self, obj: Any, filename: str) -> None:
            from sacred.serializer import flatten

            target = Path(self.dir) / filename
            tmp = target.with_name(f".{filename}.tmp")
            try:
                tmp.write_text(json.dumps(flatten(obj), sort_keys=True, indent=2))
                os.replace(tmp, target)
            except OSError:
                tmp.unlink(missing_ok=True)
                raise

    return AtomicFileStorageObserver(str(directory))


def run_experiment(config: dict[str, Any]) -> int:
    """Run ``config`` as a sacred experiment; returns the exit status."""
    from sacred import SETTINGS, Experiment
    from sacred.utils import apply_backspaces_and_linefeeds

    from run import env_label, run

    SETTINGS.CAPTURE_MODE = "sys"
    SETTINGS.HOST_INFO.CAPTURED_ENV = sorted({*SETTINGS.HOST_INFO.CAPTURED_ENV, *sweep_env.CAPTURED})
    SETTINGS.CONFIG.READ_ONLY_CONFIG = False
    experiment = Experiment("diomix", save_git_info=False)
    experiment.captured_out_filter = apply_backspaces_and_linefeeds
    experiment.add_config(config)
    sacred_dir = Path(config["local_results_path"]) / "sacred" / env_label(config) / config["name"]
    experiment.observers.append(atomic_file_observer(sacred_dir))

    @experiment.main
    def sacred_main(_run):
        seed_everything(config["seed"])
        return run(_run, config)

    try:
        with StopRequest(graceful=False):  # run.train() makes the loop's own signals graceful
            experiment.run()
    except Preempted as err:
        print(f"interrupted: {err}", file=sys.stderr)
        return EXIT_PREEMPTED
    except Aborted as err:
        print(f"interrupted: {err}", file=sys.stderr)
        return 128 + err.signum
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        print(f"run failed: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
