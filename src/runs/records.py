"""The state of a sacred run record: tells a dead RUNNING record from a live one, and a record
(or archive entry) that can be counted from a corrupt one.

A run killed by SIGKILL, the OOM killer or a lost node never updates its ``run.json``, which
then says RUNNING forever; sacred rewrites the record's ``heartbeat`` every 10 s while the run
lives, so a RUNNING record whose heartbeat is older than ``stale_after_s`` is DEAD. A resumed
run's record holds only what it logged after its checkpoint; ``with_predecessors`` puts the
metrics of the records it continues in front.

A run's config names it only with every IDENTITY_TYPES key (``config_defect``), and a metric is
``{"steps": [int, ...], "values": [number, ...]}`` of one length (``series_defect``; NaN and inf
are numbers: a diverged run logs them). ``read_config`` and ``read_metrics`` raise RecordError,
naming the file, for anything else, so that no reader counts a run it cannot name or draws a
curve shorter than the run logged.
"""
from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from sweeps.env import TOKEN_VAR

STALE_AFTER_S = 300.0
DEAD = "DEAD"
# The keys that say which run a config is, and their types: without one of them a record could
# stand for any run (a sweep would count it as every spec's, a table would put it in any row).
IDENTITY_TYPES: dict[str, type] = {"name": str, "env": str, "env_args": dict, "seed": int}


class RecordError(ValueError):
    """A record's file that cannot be taken as what it should hold; the message names the file."""


def utc_now() -> datetime:
    """Naive UTC, as sacred writes its timestamps."""
    return datetime.now(timezone.utc).replace(tzinfo=None)


def record_status(run: dict[str, Any], now: datetime | None = None, stale_after_s: float = STALE_AFTER_S) -> str:
    """``run.json``'s status, or DEAD for a RUNNING record whose last heartbeat (its start time
    before the first beat) is more than ``stale_after_s`` old."""
    status = str(run.get("status", ""))
    if status != "RUNNING":
        return status
    try:
        last = datetime.fromisoformat(run.get("heartbeat") or run["start_time"])
    except (KeyError, TypeError, ValueError):
        return status  # no time to judge by: not evidence of death
    age = ((now or utc_now()) - last).total_seconds()
    return DEAD if age > stale_after_s else status


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``, {} when missing or unreadable (a record being written)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return value if isinstance(value, dict) else {}


def record_token(run_dir: Path) -> str:
    """The token a record's run wrote under (info.json's ``token``, or for a sweep's run that died
    before its first heartbeat, run.json's ``host.ENV``); "" when neither says."""
    token = read_json(run_dir / "info.json").get("token")
    if token:
        return str(token)
    env = (read_json(run_dir / "run.json").get("host") or {}).get("ENV") or {}
    return str(env.get(TOKEN_VAR) or "")


def config_defect(config: Any) -> str:
    """Why ``config`` cannot be a run's config, "" when it can: it must be a mapping with every
    IDENTITY_TYPES key, of its type."""
    if not isinstance(config, dict):
        return f"the config is {_kind(config)}, not a mapping"
    missing = [key for key in IDENTITY_TYPES if key not in config]
    if missing:
        return f"the config lacks {', '.join(missing)} (a run's config has {', '.join(IDENTITY_TYPES)})"
    wrong = [f"{key} = {config[key]!r} is not {kind.__name__}" for key, kind in IDENTITY_TYPES.items()
             if not _is_a(config[key], kind)]
    return f"the config's {'; '.join(wrong)}" if wrong else ""


def series_defect(series: Any) -> str:
    """Why ``series`` is not one metric's ``{"steps": [int, ...], "values": [number, ...]}`` of one
    length, "" when it is (NaN and inf are numbers; the string "NaN" is not)."""
    steps = series.get("steps") if isinstance(series, dict) else None
    values = series.get("values") if isinstance(series, dict) else None
    if not isinstance(steps, list) or not isinstance(values, list) or len(steps) != len(values):
        counts = (f" (steps: {len(steps)}, values: {len(values)})"
                  if isinstance(steps, list) and isinstance(values, list) else "")
        return f'needs "steps" and "values" lists of one length{counts}'
    bad_step = next((i for i, step in enumerate(steps) if not _is_a(step, int)), None)
    if bad_step is not None:
        return f"needs integer steps: steps[{bad_step}] is {_kind(steps[bad_step])}"
    bad_value = next((i for i, value in enumerate(values) if not _is_a(value, float)), None)
    if bad_value is not None:
        return f"needs numeric values: values[{bad_value}] is {_kind(values[bad_value])}"
    return ""


def _is_a(value: Any, kind: type) -> bool:
    """``isinstance`` for JSON values: bools are neither ints nor numbers, ints are numbers."""
    if isinstance(value, bool):
        return kind is bool
    return isinstance(value, (int, float)) if kind is float else isinstance(value, kind)


def _kind(value: Any) -> str:
    """A value as an error message shows it: its JSON type and, when short, itself."""
    text = json.dumps(value, default=str)
    return f"{type(value).__name__} {text}" if len(text) <= 40 else f"a {type(value).__name__}"


def _read_object(path: Path) -> Any:
    """The JSON value in ``path``; raises RecordError naming the file when it cannot be read."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordError(f"{path}: cannot read it as JSON ({err})") from None


def read_config(path: Path) -> dict[str, Any]:
    """The run config in ``path`` (a record's config.json); raises RecordError naming the file when
    it is unreadable or names no run (``config_defect``)."""
    config = _read_object(path)
    defect = config_defect(config)
    if defect:
        raise RecordError(f"{path}: {defect}")
    return config


def read_metrics(path: Path) -> dict[str, dict[str, list]]:
    """The metrics in ``path`` (a record's metrics.json); raises RecordError naming the file and
    the metric when it is unreadable, not a mapping, or a metric is not a whole series."""
    metrics = _read_object(path)
    if not isinstance(metrics, dict):
        raise RecordError(f"{path}: the metrics are {_kind(metrics)}, not a mapping")
    for name, series in metrics.items():
        defect = series_defect(series)
        if defect:
            raise RecordError(f"{path}: metric {name!r} {defect}")
    return metrics


def series(metrics: dict[str, dict[str, list]], key: str) -> list[tuple[Any, Any]]:
    """(step, value) pairs of one metric of a sacred metrics.json ([] when it is absent)."""
    record = metrics.get(key, {})
    return list(zip(record.get("steps", []), record.get("values", [])))


def with_predecessors(run_dir: Path, metrics: dict[str, dict[str, list]]) -> dict[str, dict[str, list]]:
    """``metrics`` of the record ``run_dir``, led by what the runs it continues logged.

    A resumed run is a new record in the same sacred folder whose metrics start after its
    checkpoint's step (info.json ``resumed_from`` = ``.../models/<token>/<step>``). The run that
    wrote that checkpoint is the newest earlier record of the same token; its metrics up to the
    step (and, if it was resumed too, its predecessors') come first, so a curve is whole. Raises
    RecordError when it cannot be: no such record, or its metrics.json is corrupt (``read_metrics``)."""
    resumed_from = read_json(run_dir / "info.json").get("resumed_from")
    if not resumed_from or not Path(resumed_from).name.isdigit():
        return metrics
    step, token = int(Path(resumed_from).name), Path(resumed_from).parent.name
    earlier = sorted((int(d.name), d) for d in run_dir.parent.iterdir()
                     if d.name.isdigit() and int(d.name) < int(run_dir.name) and record_token(d) == token)
    if not earlier:
        raise RecordError(f"{run_dir}: resumed from {resumed_from}, but {run_dir.parent} holds no earlier record of "
                          f"token {token}: what the run logged up to t_env {step} is lost")
    before = earlier[-1][1]
    try:
        previous = with_predecessors(before, read_metrics(before / "metrics.json"))
    except RecordError as err:
        raise RecordError(f"{err}; {run_dir} continues that run") from None
    joined = {}
    for key in sorted(set(previous) | set(metrics)):
        head = [(s, v) for s, v in series(previous, key) if s <= step]
        tail = [(s, v) for s, v in series(metrics, key) if s > step]
        joined[key] = {"steps": [s for s, _ in head + tail], "values": [v for _, v in head + tail]}
    return joined
