"""Exploration schedules indexed by env transitions."""
from __future__ import annotations


class DecayThenFlatSchedule:
    """Linear interpolation from ``start`` to ``finish`` over ``time_length`` steps, then flat."""

    def __init__(self, start: float, finish: float, time_length: int):
        self.start = start
        self.finish = finish
        self.time_length = max(int(time_length), 1)

    def eval(self, t: int) -> float:
        if t >= self.time_length:
            return self.finish
        return self.start + (self.finish - self.start) * t / self.time_length
