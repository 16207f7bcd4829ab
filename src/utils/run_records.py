"""The state of a sacred run record: tells a dead RUNNING record from a live one.

A run killed by SIGKILL, the OOM killer or a lost node never updates its ``run.json``, which
then says RUNNING forever; sacred rewrites the record's ``heartbeat`` every 10 s while the run
lives, so a RUNNING record whose heartbeat is older than ``stale_after_s`` is DEAD. A resumed
run's record holds only what it logged after its checkpoint; ``with_predecessors`` puts the
metrics of the records it continues in front.
"""
from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from utils.sweep_env import TOKEN_VAR

STALE_AFTER_S = 300.0
DEAD = "DEAD"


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


def series(metrics: dict[str, dict[str, list]], key: str) -> list[tuple[Any, Any]]:
    """(step, value) pairs of one metric of a sacred metrics.json ([] when it is absent)."""
    record = metrics.get(key, {})
    return list(zip(record.get("steps", []), record.get("values", [])))


def with_predecessors(run_dir: Path, metrics: dict[str, dict[str, list]]) -> dict[str, dict[str, list]]:
    """``metrics`` of the record ``run_dir``, led by what the runs it continues logged.

    A resumed run is a new record in the same sacred folder whose metrics start after its
    checkpoint's step (info.json ``resumed_from`` = ``.../models/<token>/<step>``). The run that
    wrote that checkpoint is the newest earlier record of the same token; its metrics up to the
    step (and, if it was resumed too, its predecessors') come first, so a curve is whole."""
    resumed_from = read_json(run_dir / "info.json").get("resumed_from")
    if not resumed_from or not Path(resumed_from).name.isdigit():
        return metrics
    step, token = int(Path(resumed_from).name), Path(resumed_from).parent.name
    earlier = sorted((int(d.name), d) for d in run_dir.parent.iterdir()
                     if d.name.isdigit() and int(d.name) < int(run_dir.name) and record_token(d) == token)
    if not earlier:
        return metrics
    before = earlier[-1][1]
    previous = with_predecessors(before, read_json(before / "metrics.json"))
    joined = {}
    for key in sorted(set(previous) | set(metrics)):
        head = [(s, v) for s, v in series(previous, key) if s <= step]
        tail = [(s, v) for s, v in series(metrics, key) if s > step]
        joined[key] = {"steps": [s for s, _ in head + tail], "values": [v for _, v in head + tail]}
    return joined
