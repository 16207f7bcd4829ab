"""Human-readable durations for the console."""
from __future__ import annotations


def format_seconds(seconds: float) -> str:
    """``3725`` -> ``1h 02m 05s``."""
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h {minutes:02d}m {secs:02d}s" if hours else f"{minutes}m {secs:02d}s"


def time_left(done: int, total: int, elapsed: float) -> str:
    """Estimated time to finish ``total`` units when ``done`` took ``elapsed`` seconds."""
    if done <= 0:
        return "-"
    return format_seconds(elapsed / done * max(total - done, 0))
