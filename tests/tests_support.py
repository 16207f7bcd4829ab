"""Helpers imported by tests (kept out of conftest so they can be imported by name)."""
from __future__ import annotations

from collections import defaultdict

from conftest import make_args

__all__ = ["RecordingLogger", "make_args"]


class RecordingLogger:
    """Logger stand-in that keeps every logged stat."""

    def __init__(self):
        self.stats = defaultdict(list)

    def log_stat(self, key: str, value: float, t: int) -> None:
        self.stats[key].append((t, float(value)))

    def values(self, key: str) -> list[float]:
        return [v for _, v in self.stats[key]]
