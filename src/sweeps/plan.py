"""The pure half of ``src/sweep.py``: expand a grid into run specs, find the runs that already
completed, and keep the retry books. Nothing here needs Ray, so it is tested on its own.

A run spec is (alg config, env config, seed, overrides). Its ``key`` is a stable hash of those
four (overrides sorted, values parsed as YAML so ``lr=0.001`` on the command line and
``lr: 0.001`` in a grid file agree); it names the run in the sweep's books and logs.

A spec counts as completed when some ``<results>/sacred/*/*/*/run.json`` has status COMPLETED
and the ``config.json`` beside it is the config the spec builds today (``utils.config.build_config``),
EXECUTION_KEYS aside (``configs_agree``): it names a run (name, env, env_args, seed:
``runs.records.config_defect``), every key it has agrees, and every key it lacks is one added
to config/default.yaml after it was recorded, whose value in the spec is the one the code had
before the key existed (``value_before_key``), so that a new key does not invalidate finished
runs while a run the old code could not have made is never taken for done. ``resume`` is an
execution key, so a resumed run's record counts as the run it continues. A COMPLETED record whose
config.json is unreadable or names no run counts for no spec (``corrupt_records`` lists them). A
run in a run archive (``runs/archive.py``) counts as completed on the same terms.

A spec is running elsewhere while another sweep holds its claim (sweeps/task.py), a resume
by hand holds its run lock, or a matching RUNNING record of someone else (a run by hand) has a
live heartbeat. The records of the spec's own token are judged by those locks alone: a
sweep killed a second ago leaves RUNNING records with fresh heartbeats and no claim, and its
rerun resumes them at once. A RUNNING record without a heartbeat for
``runs.records.STALE_AFTER_S`` is DEAD (killed) and never holds its spec back.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import time
from dataclasses import dataclass, field
from datetime import datetime
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable

import yaml

from runs.archive import ArchivedRun
from runs.layout import ResultsFolder
from runs.lock import holder_error
from runs.records import RecordError, config_defect, read_config, record_status, record_token, utc_now
from utils.config import CONFIG_DIR, RESUME_OVERRIDABLE, build_config, load_yaml

# Keys that choose where and how a run executes, not what it computes: they are passed to the
# run but ignored by the run key and by the completed-run match (checkpoints and resumes leave
# a run's numbers as they are: docs/lifecycle.md).
EXECUTION_KEYS = frozenset({"local_results_path", "torch_threads", "use_cuda", "use_tensorboard", "save_model",
                            "save_model_interval", "keep_checkpoints", "resume", "console_metrics"})
# A record made before a config key existed lacks it, and is a run of what the code did then. A key
# is added with that behaviour as its default (a new behaviour is opted into by alg configs, as
# DIOMIX's kl_grad_scale is), so its default stands for those records; the keys added otherwise are
# here, with what the code did before them. A key added with a new behaviour as its default must
# come here too, or the sweep takes old runs for new ones.
VALUES_BEFORE_KEYS: dict[str, Any] = {
    "option_trunk_grad": True,  # before it, L_Omega and L_lambda trained the GRU trunk too (default: they stop at it)
}


class SweepError(ValueError):
    """A grid that cannot be expanded (bad seeds, bad override, bad grid file)."""


# The most seeds one --seeds range may name: as many as sweep.MAX_RUNS runs.
MAX_SEEDS = 10_000


def parse_seeds(seeds: str | int | Iterable[int]) -> list[int]:
    """``"0-9"``, ``"0,3,7-8"``, ``5`` or ``[0, 1]`` -> a sorted list of distinct seeds."""
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        return [seeds]
    if not isinstance(seeds, str):
        return sorted({int(s) for s in seeds})
    result: set[int] = set()
    for part in filter(None, (p.strip() for p in seeds.split(","))):
        lo, sep, hi = part.partition("-")
        try:
            first, last = int(lo), int(hi if sep else lo)
        except ValueError:
            raise SweepError(f"seeds '{seeds}': '{part}' is not N or N-M") from None
        if last < first:
            raise SweepError(f"seeds '{seeds}': range '{part}' is empty")
        if last - first + 1 > MAX_SEEDS:  # before building it: a huge range would take minutes
            raise SweepError(f"seeds '{seeds}': range '{part}' names {last - first + 1} seeds, more than the "
                             f"{MAX_SEEDS} a sweep may run (MAX_SEEDS)")
        result.update(range(first, last + 1))
    if not result:
        raise SweepError(f"seeds '{seeds}' names no seed")
    return sorted(result)


def parse_override_items(items: Iterable[str]) -> dict[str, Any]:
    """``["lr=0.001", "env_args.map_name=8m"]`` -> ``{"lr": 0.001, "env_args.map_name": "8m"}``
    (flat dotted keys; values read as YAML, as the `with` overrides of main.py are)."""
    result: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise SweepError(f"override '{item}' is not of the form key=value")
        result[key] = yaml.safe_load(raw) if raw != "" else ""
    return result


def format_value(value: Any) -> str:
    """The `with` text of a value that main.py reads back as the same value (JSON is YAML)."""
    if isinstance(value, str) and yaml.safe_load(value) == value:
        return value
    return json.dumps(value)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep; ``tags`` are the grid overrides that tell ablation variants apart."""

    alg: str
    env: str
    seed: int
    overrides: tuple[tuple[str, Any], ...] = ()
    tags: tuple[tuple[str, Any], ...] = ()

    @property
    def key(self) -> str:
        """12 hex digits of sha1 over (alg, env, seed, overrides less EXECUTION_KEYS)."""
        identity = {k: v for k, v in self.overrides if k not in EXECUTION_KEYS}
        text = json.dumps([self.alg, self.env, self.seed, identity], sort_keys=True, default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    def override_items(self) -> list[str]:
        """The overrides as main.py's ``key=value`` arguments."""
        return [f"{k}={format_value(v)}" for k, v in self.overrides]

    def argv(self) -> list[str]:
        """The arguments of ``main.main`` (or ``python src/main.py``) for this run."""
        return [f"--config={self.alg}", f"--env-config={self.env}", "with", f"seed={self.seed}", *self.override_items()]

    def label(self) -> str:
        tags = "".join(f" {k}={format_value(v)}" for k, v in self.tags)
        return f"{self.alg} on {self.env} seed {self.seed}{tags}"


@dataclass
class Grid:
    """Algs x envs x seeds x every combination of the ``grid`` values, with fixed ``overrides``."""

    algs: list[str]
    envs: list[str]
    seeds: list[int]
    overrides: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)

    def expand(self) -> list[RunSpec]:
        """Every run spec, seed-major so that a sweep cut short has every variant at low seeds."""
        if not self.algs or not self.envs or not self.seeds:
            raise SweepError("a sweep needs at least one alg, one env config and one seed")
        clash = {"seed"} & (set(self.overrides) | set(self.grid))
        if clash:
            raise SweepError("set seeds with --seeds (or `seeds:` in the grid file), not as an override")
        keys = sorted(self.grid)
        combos = [dict(zip(keys, values)) for values in itertools.product(*(self.grid[k] for k in keys))]
        specs = []
        for seed, env, alg, combo in itertools.product(self.seeds, self.envs, self.algs, combos):
            overrides = {**self.overrides, **combo}
            specs.append(RunSpec(alg, env, seed, tuple(sorted(overrides.items())), tuple(sorted(combo.items()))))
        return specs


def load_grid_file(path: Path) -> Grid:
    """Read a YAML grid: ``algs``, ``envs``, ``seeds`` ("0-9" or a list), optional
    ``overrides: {key: value}`` and ``grid: {key: [v1, v2, ...]}``."""
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise SweepError(f"cannot read grid file {path}: {err}") from err
    unknown = set(data) - {"algs", "envs", "seeds", "overrides", "grid"}
    if unknown:
        raise SweepError(f"grid file {path}: unknown keys {sorted(unknown)} (valid: algs, envs, seeds, overrides, grid)")
    grid = data.get("grid") or {}
    if not all(isinstance(v, list) and v for v in grid.values()):
        raise SweepError(f"grid file {path}: every `grid` entry must be a non-empty list of values")
    return Grid(_as_list(data.get("algs")), _as_list(data.get("envs")), parse_seeds(data.get("seeds", "0")),
                dict(data.get("overrides") or {}), dict(grid))


def _as_list(value: Any) -> list[str]:
    """``"qmix"`` or ``[qmix, vdn]`` (YAML) -> a list of names."""
    return [value] if isinstance(value, str) else list(value or [])


def expected_config(spec: RunSpec, config_dir: Path = CONFIG_DIR) -> dict[str, Any]:
    """The full config ``main.py`` builds for this spec (raises ConfigError for a bad spec)."""
    return build_config(spec.alg, spec.env, [f"seed={spec.seed}", *spec.override_items()], config_dir)


# What a record lacking a key that has no default is taken to hold: nothing any config holds.
NO_VALUE = object()


@lru_cache(maxsize=None)
def schema_defaults() -> dict[str, Any]:
    """config/default.yaml: every key's default (read once per process)."""
    return load_yaml(CONFIG_DIR / "default.yaml")


def value_before_key(key: str) -> Any:
    """The value whose behaviour the code had before config key ``key`` existed: VALUES_BEFORE_KEYS's,
    else its default (NO_VALUE, equal to nothing, for a key config/default.yaml does not have)."""
    return VALUES_BEFORE_KEYS[key] if key in VALUES_BEFORE_KEYS else schema_defaults().get(key, NO_VALUE)


def configs_agree(expected: dict[str, Any], recorded: Any) -> bool:
    """True when ``recorded`` is a config of the run that ``expected`` (a built config, with every
    key of config/default.yaml) describes, EXECUTION_KEYS aside: it names a run (``config_defect``:
    name, env, env_args and seed present), every key of ``expected`` it has agrees (env_args entry
    for entry), and every key it lacks has in ``expected`` the value the code had before that key
    existed (``value_before_key``). Keys only ``recorded`` has (since removed) are not compared."""
    if config_defect(recorded):
        return False
    return all(recorded[key] == value if key in recorded else value_before_key(key) == value
               for key, value in expected.items() if key not in EXECUTION_KEYS)


def _status_of(run_json: Path, now: datetime) -> str | None:
    """The ``record_status`` of the record whose run.json is ``run_json``; None when run.json
    cannot be read (a record being written, or a broken one: it has no status)."""
    try:
        return record_status(json.loads(run_json.read_text()), now)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return None


def records_with_status(results: Path, status: str) -> list[tuple[Path, dict[str, Any], str]]:
    """(run dir, recorded config, its run's token or "") of every sacred run under ``results/sacred``
    whose ``record_status`` is ``status`` (COMPLETED, RUNNING for a live run, DEAD, ...) and whose
    config.json names a run (``runs.records.read_config``; ``corrupt_records`` lists the others)."""
    records = []
    now = utc_now()
    for run_json in ResultsFolder(results).sacred_run_files():
        if _status_of(run_json, now) != status:
            continue
        try:
            config = read_config(run_json.parent / "config.json")
        except RecordError:
            continue  # matches no spec; a COMPLETED one is reported by corrupt_records
        records.append((run_json.parent, config, record_token(run_json.parent)))
    return records


def corrupt_records(results: Path) -> dict[Path, str]:
    """``{run dir: why}`` of the COMPLETED records under ``results/sacred`` whose config.json is
    unreadable or names no run: done by their run.json, they count for no spec."""
    corrupt = {}
    now = utc_now()
    for run_json in ResultsFolder(results).sacred_run_files():
        if _status_of(run_json, now) != "COMPLETED":
            continue
        try:
            read_config(run_json.parent / "config.json")
        except RecordError as err:
            corrupt[run_json.parent] = str(err)
    return corrupt


def spec_token(spec: RunSpec, config: dict[str, Any]) -> str:
    """The fixed token of ``spec``'s run (``config``: its expected one), ``<alg>_<env>_seed<S>_<12 hex>``,
    with which a sweep launches it (sweeps/env.py) and finds its checkpoints again. The digest covers
    the config less the keys a resume may change (utils.config.RESUME_OVERRIDABLE) and
    ``local_results_path`` (the token lives in it), so a checkpoint found under the token is always one
    its spec can resume."""
    identity = {k: v for k, v in config.items() if k not in RESUME_OVERRIDABLE and k != "local_results_path"}
    digest = hashlib.sha1(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return f"{spec.alg}_{spec.env}_seed{spec.seed}_{digest}"


def find_completed(specs: Iterable[RunSpec], configs: dict[str, dict[str, Any]], status: str = "COMPLETED") -> dict[str, Path]:
    """``{spec.key: run dir}`` for the specs with a record of ``status``; ``configs`` maps each
    spec key to its expected config (whose ``local_results_path`` says where to look). For
    RUNNING, only records of someone else than this spec's sweep runs count (see find_running)."""
    by_results: dict[str, list[tuple[Path, dict[str, Any], str]]] = {}
    done = {}
    for spec in specs:
        expected = configs[spec.key]
        root = expected["local_results_path"]
        if root not in by_results:
            by_results[root] = records_with_status(Path(root), status)
        own = spec_token(spec, expected) if status == "RUNNING" else None
        for run_dir, recorded, token in by_results[root]:
            if configs_agree(expected, recorded) and (own is None or token != own):
                done[spec.key] = run_dir
                break
    return done


def find_archived(specs: Iterable[RunSpec], configs: dict[str, dict[str, Any]],
                  runs: list[ArchivedRun]) -> dict[str, str]:
    """``{spec.key: archived run id}`` for the specs whose expected config (``configs`` by spec
    key) agrees with the config of one of the archived ``runs``, as a completed record would."""
    found = {}
    for spec in specs:
        match = next((r.run for r in runs if configs_agree(configs[spec.key], r.config)), None)
        if match is not None:
            found[spec.key] = match
    return found


def find_running(specs: Iterable[RunSpec], configs: dict[str, dict[str, Any]]) -> dict[str, str]:
    """``{spec.key: why}`` for the specs being run elsewhere: their claim is held by another
    sweep, their run lock by a resume by hand, or a live RUNNING record by someone else matches them."""
    specs = list(specs)
    running = {key: str(path) for key, path in find_completed(specs, configs, status="RUNNING").items()}
    for spec in specs:
        config = configs[spec.key]
        results = ResultsFolder(config["local_results_path"])
        token = spec_token(spec, config)
        holder = holder_error(results.claim_dir(spec.key)) or holder_error(results.models_dir(token))
        if holder:
            running[spec.key] = str(holder)
    return running


@dataclass
class Attempt:
    """The books of one spec: tries so far, the last error, and the duration of a success."""

    spec: RunSpec
    tries: int = 0
    error: str = ""
    seconds: float | None = None
    started: float | None = None


class RetryBook:
    """Which specs are pending, running, done or failed; a failure goes back to pending until
    the spec has been tried ``1 + max_retries`` times (or at once, for a non-retryable one)."""

    def __init__(self, specs: Iterable[RunSpec], max_retries: int, skipped: Iterable[str] = ()):
        self.max_retries = max_retries
        self.skipped = set(skipped)
        self.attempts = {s.key: Attempt(s) for s in specs if s.key not in self.skipped}
        self.pending = list(self.attempts)
        self.running: set[str] = set()
        self.done: list[str] = []
        self.failed: list[str] = []

    def start_next(self, now: float | None = None) -> RunSpec | None:
        """Take the next pending spec (None when there is none) and count a try."""
        if not self.pending:
            return None
        key = self.pending.pop(0)
        attempt = self.attempts[key]
        attempt.tries += 1
        attempt.started = time.time() if now is None else now
        self.running.add(key)
        return attempt.spec

    def succeed(self, key: str, now: float | None = None) -> None:
        """Record a completed try and its duration."""
        attempt = self.attempts[key]
        self.running.discard(key)
        attempt.seconds = (time.time() if now is None else now) - (attempt.started or 0.0)
        attempt.error = ""
        self.done.append(key)

    def skip(self, key: str) -> None:
        """A started spec that turned out completed or taken by another sweep: not this one's."""
        self.running.discard(key)
        self.attempts.pop(key)
        self.skipped.add(key)

    def fail(self, key: str, error: str, retryable: bool = True) -> bool:
        """Record a failed try; True when the spec goes back to pending for another try."""
        attempt = self.attempts[key]
        self.running.discard(key)
        attempt.error = error
        if retryable and attempt.tries <= self.max_retries:
            self.pending.append(key)
            return True
        self.failed.append(key)
        return False

    @property
    def finished(self) -> bool:
        """Nothing pending and nothing running."""
        return not self.pending and not self.running

    def eta_seconds(self, parallel: int) -> float | None:
        """Seconds left: mean duration of this sweep's successes x runs left / parallel runs
        (None before the first success)."""
        durations = [self.attempts[k].seconds for k in self.done]
        if not durations:
            return None
        left = len(self.pending) + len(self.running)
        return sum(durations) / len(durations) * left / max(1, parallel)

    def progress(self, parallel: int) -> str:
        """One console line: done / running / failed / pending and the ETA."""
        eta = self.eta_seconds(parallel)
        eta_text = "?" if eta is None else _duration(eta)
        total = len(self.attempts)
        return (f"{len(self.done)}/{total} done, {len(self.running)} running, {len(self.failed)} failed, "
                f"{len(self.pending)} pending ({len(self.skipped)} skipped: completed or running elsewhere) | ETA {eta_text}")


def _duration(seconds: float) -> str:
    """``1h05m`` or ``4m09s``."""
    minutes, secs = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"
