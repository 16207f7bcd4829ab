"""Config loading, merging, `with` overrides and validation against config/default.yaml.

config/default.yaml is the schema: its keys are the valid keys and the type of each default is
the type a value must have; RANGES below gives the allowed values of the numeric keys. Errors
are raised as ConfigError with a message that names the key (and the closest valid key, or the
value and its allowed range) or the file (and the files that exist).
"""
from __future__ import annotations

import copy
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from utils.logging import CONSOLE_METRICS

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"

# Keys whose value is a dict validated by its consumer (the env factory), not by this schema.
OPEN_DICTS = {"env_args"}
# Keys whose default is null ("follow another key"), with the type a set value must have.
NULLABLE = {"option_epsilon_start": float, "option_epsilon_finish": float, "option_epsilon_anneal_time": int}


class ConfigError(ValueError):
    """A config that cannot be run: unknown key, wrong type, missing file, bad override."""


def load_yaml(path: Path) -> dict[str, Any]:
    """Read one YAML config file; a missing file names the path and lists what exists."""
    if not path.is_file():
        existing = sorted(p.stem for p in path.parent.glob("*.yaml")) if path.parent.is_dir() else []
        raise ConfigError(
            f"config file not found: {path}\n  available in {path.parent}: {', '.join(existing) or '(none)'}"
        )
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as err:
        raise ConfigError(f"cannot parse {path}: {err}") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of keys to values, got {type(data).__name__}")
    return data


def recursive_update(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """Return a copy of ``base`` with ``update`` merged in (nested dicts merged key by key)."""
    merged = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = recursive_update(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """Turn ``["lr=0.1", "env_args.map_name=3m"]`` into a nested dict; values are read as YAML."""
    result: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override '{item}' is not of the form key=value")
        dotted, raw = item.split("=", 1)
        if not dotted:
            raise ConfigError(f"override '{item}' has an empty key")
        try:
            value = yaml.safe_load(raw) if raw != "" else ""
        except yaml.YAMLError as err:
            raise ConfigError(f"override '{item}': cannot parse value '{raw}': {err}") from err
        node = result
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override '{item}' conflicts with another override of '{part}'")
        node[leaf] = value
    return result


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Check ``value`` against the type of ``default``; return it converted where lossless."""
    if value is None:
        raise ConfigError(f"config key '{key}' must not be null (expected {type(default).__name__})")
    expected = type(default)
    if expected is bool:
        if isinstance(value, bool):
            return value
    elif expected is int:
        if isinstance(value, str):
            value = _number(value)
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif expected is float:
        if isinstance(value, str):
            value = _number(value)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif isinstance(value, expected):
        return value
    raise ConfigError(
        f"config key '{key}' expects {expected.__name__}, got {type(value).__name__} {value!r}"
    )


def _number(text: str) -> Any:
    """YAML 1.1 reads ``1e-3`` as a string; accept such numbers for numeric keys."""
    try:
        return float(text)
    except ValueError:
        return text


def validate(config: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """Return ``config`` with values type-checked against ``schema`` (the defaults).

    Raises ConfigError naming the first unknown key with its closest valid key, or the first
    key whose value has the wrong type.
    """
    unknown = [k for k in config if k not in schema]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(key, list(schema), n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(f"unknown config key '{key}'{hint}")
    checked = {}
    for key, value in config.items():
        default = schema[key]
        if key in OPEN_DICTS:
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{key}' expects a mapping, got {type(value).__name__}")
            checked[key] = value
        elif key in NULLABLE:
            checked[key] = None if value is None else _coerce(key, value, NULLABLE[key]())
        else:
            checked[key] = _coerce(key, value, default)
    return checked


@dataclass(frozen=True)
class Range:
    """Allowed values of a numeric key: ``low <= value <= high`` (``<`` where open); None: unbounded."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    finite: bool = True

    def contains(self, value: float) -> bool:
        """Written so that NaN is outside every range."""
        if self.finite and not math.isfinite(value):
            return False
        above = self.low is None or (value > self.low if self.low_open else value >= self.low)
        below = self.high is None or (value < self.high if self.high_open else value <= self.high)
        return bool(above and below)

    def __str__(self) -> str:
        low = "-inf" if self.low is None else _bound(self.low)
        high = "inf" if self.high is None else _bound(self.high)
        opening = "(" if self.low_open or self.low is None else "["
        closing = ")" if self.high_open or self.high is None else "]"
        unbounded = self.low is None or self.high is None
        return f"{opening}{low}, {high}{closing}" + (" and finite" if self.finite and unbounded else "")


def _bound(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


POSITIVE = Range(0, None, low_open=True)
AT_LEAST_1 = Range(1)
NON_NEGATIVE = Range(0)
PROBABILITY = Range(0, 1)
# The allowed values of the numeric keys of config/default.yaml (and of the env_args keys the
# envs share), checked on the merged config before anything is written. A key added to
# default.yaml without an entry here is type-checked only.
RANGES: dict[str, Range] = {
    "seed": Range(0, 2**32 - 1),  # np.random.seed takes [0, 2**32)
    **dict.fromkeys(("t_max", "torch_threads", "batch_size_run", "train_every", "updates_per_train", "test_interval",
                     "test_nepisode", "buffer_size",
                     "batch_size", "rnn_hidden_dim", "mixing_embed_dim", "hypernet_embed", "target_update_interval",
                     "save_model_interval", "n_options", "n_subtasks", "subtask_dim", "chunk_length",
                     "env_args.max_steps", "env_args.max_cycles", "env_args.n_agents"), AT_LEAST_1),
    **dict.fromkeys(("lr", "optim_eps", "agent_init_scale", "mixer_init_scale", "grad_norm_clip", "kappa"),
                    POSITIVE),
    "q_divergence_bound": Range(0, None, low_open=True, finite=False),  # inf: never warn
    # SMAX multiplies every reward by it: 0 erases the rewards (nothing to learn), a negative scale
    # rewards losing, and NaN / inf make every TD target non-finite
    "env_args.reward_scale": POSITIVE,
    **dict.fromkeys(("epsilon_start", "epsilon_finish", "gamma"), PROBABILITY),
    # log intervals of 0 log at every opportunity (every update, every rollout)
    **dict.fromkeys(("log_interval", "runner_log_interval", "learner_log_interval"), NON_NEGATIVE),
    **dict.fromkeys(("weight_decay", "epsilon_anneal_time", "load_step", "beta_omega", "beta_lambda",
                     "option_trace_episodes", "lambda_phi", "lambda_h", "keep_checkpoints"), NON_NEGATIVE),
    "optim_alpha": Range(0, 1, high_open=True),
    # null (default.yaml): "same as the action epsilon"; else a probability
    **dict.fromkeys(("option_epsilon_start", "option_epsilon_finish"), PROBABILITY),
    "option_epsilon_anneal_time": NON_NEGATIVE,
}
# Keys that become a single folder name under results/.
NAME_KEYS = ("name",)
# String keys with a fixed set of values (each read by one builder: optimizer by
# learners.utils.build_optimiser, console_metrics by utils.logging.Logger); registry names are
# checked by preflight.check_components.
CHOICES: dict[str, tuple[str, ...]] = {"optimizer": ("adam", "adamw", "rmsprop"), "console_metrics": CONSOLE_METRICS}
# Keys that name a folder: empty would write into the current directory.
PATH_KEYS = ("local_results_path",)


def check_ranges(config: dict[str, Any], ranges: dict[str, Range] = RANGES) -> None:
    """Raise ConfigError naming the first key whose value is outside its range (or that names
    a folder with a path separator), a ``batch_size`` the buffer can never provide, a value
    outside CHOICES and an empty PATH_KEYS folder."""
    for key, allowed in ranges.items():
        parent, _, leaf = key.rpartition(".")
        node = config.get(parent, {}) if parent else config
        if not isinstance(node, dict) or leaf not in node:
            continue
        value = node[leaf]
        if value is None and key in NULLABLE:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not allowed.contains(value):
            raise ConfigError(f"config key '{key}' = {value!r} is out of range: allowed {allowed}")
    if "batch_size" in config and "buffer_size" in config and config["batch_size"] > config["buffer_size"]:
        raise ConfigError(f"config key 'batch_size' = {config['batch_size']} exceeds buffer_size "
                          f"{config['buffer_size']}: no batch could ever be sampled")
    for key in NAME_KEYS:
        if key in config:
            check_name(f"config key '{key}'", config[key])
    for key, valid in CHOICES.items():
        if key in config and config[key] not in valid:
            raise ConfigError(f"config key '{key}': unknown value {config[key]!r} (valid: {', '.join(valid)})")
    for key in PATH_KEYS:
        if key in config and not str(config[key]).strip():
            raise ConfigError(f"config key '{key}' is empty: it would write into the current directory; "
                              f"name a folder (default: results)")


def check_evaluate_source(config: dict[str, Any]) -> None:
    """Refuse ``evaluate`` without networks to load: with no ``checkpoint_path`` it would evaluate
    untrained ones and exit 0. (With ``resume``, check_checkpoints names what is wrong: a resumed
    run keeps the checkpoint's evaluate.)"""
    if config.get("evaluate") and not (config.get("checkpoint_path") or config.get("resume")):
        raise ConfigError("config key 'evaluate' = True needs 'checkpoint_path' (the networks to evaluate); "
                          "without one it would evaluate untrained networks")


def check_name(what: str, name: str) -> None:
    """``name`` must be one plain folder / file name: no separators, not ``.`` or ``..``."""
    if name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        raise ConfigError(f"{what} = {name!r} must be a plain name, without '/' or '..'")


# Keys about a config file itself, not config keys: ``base`` names the file of the same folder it
# builds on (its keys first, this file's over them); ``variants`` (a dotted config key) lets
# ``NAME_<value>`` stand for this file with that key set to ``<value>``, e.g. smax_2s3z.
META_KEYS = ("base", "variants")


def load_layer(folder: Path, name: str, chain: tuple[str, ...] = ()) -> dict[str, Any]:
    """The keys of config ``name`` in ``folder``: ``NAME.yaml`` over the chain of its ``base``
    files, or, with no such file, the family file ``PREFIX.yaml`` that declares ``variants`` with
    that key set to the rest of the name. A missing name lists the files and families there."""
    if name in chain:
        raise ConfigError(f"{folder / name}.yaml: 'base' chain loops: {' -> '.join((*chain, name))}")
    path = folder / f"{name}.yaml"
    if not path.is_file():
        return _family_member(folder, name, chain)
    data = load_yaml(path)
    base = data.pop("base", None)
    data.pop("variants", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{path}: 'base' must name a config file of {folder}, got {base!r}")
    return recursive_update(load_layer(folder, base, (*chain, name)), data)


def _family_member(folder: Path, name: str, chain: tuple[str, ...]) -> dict[str, Any]:
    families = {p.stem: variants for p in sorted(folder.glob("*.yaml"))
                if isinstance(variants := load_yaml(p).get("variants"), str)}
    for family, dotted in families.items():
        if name.startswith(f"{family}_") and len(name) > len(family) + 1:
            return recursive_update(load_layer(folder, family, chain),
                                    parse_overrides([f"{dotted}={name[len(family) + 1:]}"]))
    existing = sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []
    also = "".join(f"; and {family}_<{dotted}>" for family, dotted in families.items())
    raise ConfigError(f"config file not found: {folder / name}.yaml\n  available in {folder}: "
                      f"{', '.join(existing) or '(none)'}{also}")


def build_config(alg: str, env: str, overrides: list[str], config_dir: Path = CONFIG_DIR) -> dict[str, Any]:
    """Merge default.yaml, envs/ENV.yaml, algs/ALG.yaml (each over its ``base`` chain; ENV may
    name a member of a family, e.g. smax_2s3z) and the `with` overrides; validate types
    (against the defaults), ranges (RANGES) and that ``evaluate`` has networks to load."""
    check_name("--config", alg)
    check_name("--env-config", env)
    schema = load_yaml(config_dir / "default.yaml")
    env_config = load_layer(config_dir / "envs", env)
    alg_config = load_layer(config_dir / "algs", alg)
    config = schema
    for layer, source in ((env_config, f"envs/{env}.yaml"), (alg_config, f"algs/{alg}.yaml")):
        try:
            validate(layer, schema)
        except ConfigError as err:
            raise ConfigError(f"{source}: {err}") from None
        config = recursive_update(config, layer)
    config = recursive_update(config, parse_overrides(overrides))
    config = validate(config, schema)
    if not config["name"]:
        config["name"] = alg
    check_ranges(config)
    check_evaluate_source(config)
    return config


# Keys a resumed run may change; every other key must equal the checkpoint's. (console_metrics
# changes only the console; a checkpoint made before it existed resumes with the command line's.)
RESUME_OVERRIDABLE = ("t_max", "resume", "torch_threads", "use_cuda", "console_metrics")


def merge_resume_config(config: dict[str, Any], saved: dict[str, Any], t_env: int) -> dict[str, Any]:
    """The config of a resumed run: the checkpoint's ``saved`` config with the
    RESUME_OVERRIDABLE keys of the command line's ``config``.

    Raises ConfigError naming every other key whose value differs (the command line must be the
    original run's), and when the checkpoint is already at or past ``t_max`` (a finished run).
    """
    differing = [k for k in sorted(set(config) | set(saved)) if k not in RESUME_OVERRIDABLE and config.get(k) != saved.get(k)]
    if differing:
        changes = ", ".join(f"'{k}' ({saved.get(k)!r} in the checkpoint, {config.get(k)!r} now)" for k in differing)
        raise ConfigError(f"resume: the config differs from the checkpoint's in {changes}; "
                          f"rerun the original command with resume=... (only {', '.join(RESUME_OVERRIDABLE)} may change)")
    if t_env >= config["t_max"]:
        raise ConfigError(f"resume: the run is finished (checkpoint at t_env {t_env} >= t_max {config['t_max']}); "
                          f"raise t_max to continue it")
    return {**saved, **{k: config[k] for k in RESUME_OVERRIDABLE}}
