"""One Logger fanning every stat out to the console, TensorBoard and sacred's metrics."""
from __future__ import annotations

import logging
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np


class CurrentStderrHandler(logging.StreamHandler):
    """A StreamHandler that writes to whatever ``sys.stderr`` is when a record is emitted:
    sacred's output capture swaps ``sys.stderr`` per run, and a handler created before the run
    (by an earlier run in the same process) would otherwise bypass the run's cout.txt."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        """The stream is always the current sys.stderr; the one StreamHandler sets is ignored."""


def get_console_logger() -> logging.Logger:
    """The project's console logger (one handler, time-stamped lines)."""
    logger = logging.getLogger("diomix")
    if not logger.handlers:
        handler = CurrentStderrHandler()
        handler.setFormatter(logging.Formatter("[%(levelname)s %(asctime)s] %(message)s", "%H:%M:%S"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
        logger.propagate = False
    return logger


# The values of config key ``console_metrics`` (checked with the config: utils.config.CHOICES).
CONSOLE_METRICS = ("compact", "all")
# The compact block's stats (``console_metrics: compact``), in order, with their labels; a block
# shows those logged since the last one: the return and win rate (where the env reports one) of
# the training and the test episodes, the loss, epsilon, and, from controllers that execute
# options (controllers/option_analytics.py), the test episodes' option switch rate and mean duration.
COMPACT_STATS: tuple[tuple[str, str], ...] = (
    ("return_mean", "return"),
    ("test_return_mean", "test return"),
    ("won_mean", "win rate"),
    ("test_won_mean", "test win rate"),
    ("loss", "loss"),
    ("epsilon", "epsilon"),
    ("test_option_switch_rate", "option switch rate"),
    ("test_option_duration_mean", "option duration"),
)


class Logger:
    """``log_stat(key, value, t)`` records a scalar at env step ``t`` in every sink.

    Sinks: TensorBoard (``setup_tb``), sacred's metrics.json (``setup_sacred``), and the
    console summary ``print_recent_stats`` (mean of the values logged since the last summary):
    with ``console_metrics`` ``"compact"`` the COMPACT_STATS on one line, with ``"all"`` every
    stat. TensorBoard and sacred get every stat either way.
    """

    def __init__(self, console: logging.Logger, console_metrics: str = "all"):
        self.console = console
        self.console_metrics = console_metrics
        self.tb_writer = None
        self.tb_dir: Path | None = None
        self.sacred_run = None
        self.recent: dict[str, list[tuple[int, float]]] = defaultdict(list)

    def setup_tb(self, directory: Path, purge_step: int | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.tb_dir = Path(directory)
        self.tb_writer = SummaryWriter(log_dir=str(directory), purge_step=purge_step)

    def _tb_call(self, method: str, *args: Any) -> None:
        """``tb_writer.<method>(*args)``, a failed write re-raised naming the event folder: the
        writer's thread reports a full disk as a bare ENOSPC, without the path."""
        try:
            getattr(self.tb_writer, method)(*args)
        except OSError as err:
            raise OSError(err.errno, err.strerror or str(err), str(self.tb_dir)) from err

    def setup_sacred(self, sacred_run: Any) -> None:
        self.sacred_run = sacred_run

    def log_stat(self, key: str, value: float, t: int) -> None:
        value = float(value)
        self.recent[key].append((t, value))
        if self.tb_writer is not None:
            self._tb_call("add_scalar", key, value, t)
        if self.sacred_run is not None:
            self.sacred_run.log_scalar(key, value, t)

    def log_timing(self, key: str, value: float, t: int) -> None:
        """A wall-clock stat: console and TensorBoard like any stat, but kept out of sacred's
        metrics.json (in sacred's info.json under ``timing`` instead) so that metrics.json is a
        deterministic function of the config and seed."""
        value = float(value)
        self.recent[key].append((t, value))
        if self.tb_writer is not None:
            self._tb_call("add_scalar", key, value, t)
        if self.sacred_run is not None:
            self.sacred_run.info.setdefault("timing", {}).setdefault(key, []).append([t, value])

    def print_recent_stats(self, header: str) -> None:
        """One console block of the stats logged since the last one (their means): ``header``,
        then the compact line or every stat, four per line (``console_metrics``)."""
        means = {key: float(np.mean([v for _, v in values])) for key, values in self.recent.items()}
        if self.console_metrics == "compact":
            shown = [f"{label} {means[key]:.4g}" for key, label in COMPACT_STATS if key in means]
            lines = [header] + (["  " + " | ".join(shown)] if shown else [])
        else:
            items = [f"{key:>22}: {mean:10.4f}" for key, mean in sorted(means.items())]
            lines = [header] + ["\t".join(items[i : i + 4]) for i in range(0, len(items), 4)]
        self.console.info("\n".join(lines))
        self.recent.clear()

    def close(self) -> None:
        if self.tb_writer is not None:
            self._tb_call("close")
