"""Command line: ``python src/main.py --config=ALG --env-config=ENV [with key=value ...]``.

Merges config/default.yaml, config/envs/ENV.yaml, config/algs/ALG.yaml and the overrides,
validates the result (unknown keys, types, registry names, env_args) before anything runs,
then runs it as a sacred experiment observed at results/sacred/<env>/<alg>/<id>/.
"""
from __future__ import annotations

import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from utils.config import ConfigError, build_config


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
    from components.action_selectors import REGISTRY as selectors
    from controllers import REGISTRY as macs
    from envs import REGISTRY as envs
    from learners import REGISTRY as learners
    from modules.agents import REGISTRY as agents
    from modules.mixers import REGISTRY as mixers
    from runners import REGISTRY as runners

    for key, registry in (("env", envs), ("runner", runners), ("mac", macs), ("agent", agents),
                          ("action_selector", selectors), ("learner", learners), ("mixer", mixers)):
        if config[key] not in registry:
            raise ConfigError(f"config key '{key}': unknown value '{config[key]}' (valid: {', '.join(sorted(registry))})")
    try:
        envs[config["env"]](batch_size=1, **config["env_args"]).close()
    except (TypeError, ValueError, KeyError) as err:
        raise ConfigError(f"env '{config['env']}' rejects env_args {config['env_args']}: {err}") from err


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def main(argv: list[str]) -> int:
    try:
        alg, env, overrides = parse_argv(argv)
        config = build_config(alg, env, overrides)
        check_components(config)
    except ConfigError as err:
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
