"""The state of a sacred run record: tells a dead RUNNING record from a live one.

A run killed by SIGKILL, the OOM killer or a lost node never updates its ``run.json``, which
then says RUNNING forever; sacred rewrites the record's ``heartbeat`` every 10 s while the run
lives, so a RUNNING record whose heartbeat is older than ``stale_after_s`` is DEAD.
"""
from __future__ import annotations

from datetime import datetime, timezone
from typing import Any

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
