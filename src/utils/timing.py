"""Human-readable durations and the training loop's progress for the console."""
from __future__ import annotations


def format_seconds(seconds: float) -> str:
    """``3725`` -> ``1h 02m 05s``."""
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h {minutes:02d}m {secs:02d}s" if hours else f"{minutes}m {secs:02d}s"


class ProgressClock:
    """The env steps per second of a loop from env step ``t_start`` (at time ``start``) to
    ``t_max``, and its time left, read at each console log.

    The first log marks the end of start-up: compiling the env kernels and the first rollout make
    the first interval far slower than the rest, so an estimate from it overstates the time left
    many times over. From the second log on, the rate is the env steps per second since that mark
    and the time left is the steps left at that rate; at the first log the rate is the one since
    ``start`` and there is no estimate yet ("-")."""

    def __init__(self, t_start: int, t_max: int, start: float):
        self.t_start, self.t_max, self.start = t_start, t_max, start
        self.steady_from: tuple[int, float] | None = None

    def tick(self, t_env: int, now: float) -> tuple[float, str]:
        """``(env steps per second, time left)`` at a log at env step ``t_env`` and time ``now``."""
        if self.steady_from is None:
            self.steady_from = (t_env, now)
            return (t_env - self.t_start) / max(now - self.start, 1e-9), "-"
        t_mark, mark = self.steady_from
        rate = (t_env - t_mark) / max(now - mark, 1e-9)
        return rate, format_seconds(max(self.t_max - t_env, 0) / rate) if rate > 0 else "-"
