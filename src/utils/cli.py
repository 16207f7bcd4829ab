"""The command line every entry point shares: ``--config=ALG --env-config=ENV [with key=value ...]``."""
from __future__ import annotations

from utils.config import ConfigError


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
