"""Graceful stop on SIGTERM, SIGINT and SIGHUP (what schedulers and Ctrl-C send).

In the training loop the first signal only sets ``StopRequest.signum``; the loop finishes its
current iteration, writes a checkpoint and raises Preempted (sacred records the run INTERRUPTED;
main.py exits EXIT_PREEMPTED). A second signal while the iteration still runs, or a first one
outside the training loop (setup, evaluation), aborts at once with Aborted (a KeyboardInterrupt,
so sacred records INTERRUPTED too; main.py exits 128 + the signal number).

Once the loop, with a stop requested, begins the stop's checkpoint (``StopRequest.commit``), the
stop is *committed*: until the outermost StopRequest exits (main.py's, after sacred recorded the
run), a further signal is only logged. Aborting then would lose what is nearly done, the
checkpoint of a few seconds' write or sacred's INTERRUPTED record (a RUNNING one reads as DEAD),
and gain nothing: what is left is that write, that record and the exit (75).
"""
from __future__ import annotations

import logging
import signal
import threading
from types import FrameType

import utils  # noqa: F401  before sacred: it filters the pkg_resources warning sacred gives (utils/__init__.py)
from sacred.utils import SacredInterrupt

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# sysexits.h EX_TEMPFAIL: "a temporary failure; retry", what a requeueing scheduler wants to see.
EXIT_PREEMPTED = 75

# StopRequests in force (nested: main.py's around sacred, run.train's around the loop), and whether
# the stop they serve is committed; the outermost one's exit ends the commitment.
_depth = 0
_committed = False


class Preempted(SacredInterrupt):
    """The run stopped on a signal after writing a checkpoint (or with save_model false, without one)."""

    STATUS = "INTERRUPTED"

    def __init__(self, signum: int, t_env: int, checkpoint: str):
        where = f"resume with resume={checkpoint}" if checkpoint else "no checkpoint written (save_model is false)"
        super().__init__(f"stopped by {signal.Signals(signum).name} at t_env {t_env}; {where}")


class Aborted(KeyboardInterrupt):
    """A second signal, or one outside the training loop: stop now, without a checkpoint."""

    def __init__(self, signum: int, second: bool):
        super().__init__(f"aborted by {'a second ' if second else ''}{signal.Signals(signum).name}")
        self.signum = signum


class StopRequest:
    """``with StopRequest() as stop:`` installs the handlers (main thread only: Python delivers
    signals there) and restores the previous ones on exit; ``stop.signum`` is the first signal.
    With ``graceful`` false (outside the training loop, where no iteration can end) the first
    signal already aborts, so that SIGTERM too ends as an INTERRUPTED record, not a dead RUNNING one."""

    def __init__(self, graceful: bool = True) -> None:
        self.signum: int | None = None
        self.graceful = graceful
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "StopRequest":
        global _depth
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
        _depth += 1
        return self

    def __exit__(self, *exc: object) -> None:
        global _depth, _committed
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        _depth -= 1
        if _depth == 0:
            _committed = False

    def commit(self) -> None:
        """The stop's checkpoint begins (call it only once ``signum`` is set): from now on a
        signal no longer aborts, here or in the StopRequests around this one."""
        global _committed
        _committed = True

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.graceful and self.signum is None:
            self.signum = signum
            logging.getLogger("diomix").warning(f"{name}: finishing this iteration, then writing a checkpoint and "
                                                f"stopping; send it again to abort at once")
        elif _committed:
            logging.getLogger("diomix").warning(f"{name}: already stopping (its checkpoint is being or has been "
                                                f"written); the run ends as soon as it is recorded")
        else:
            raise Aborted(signum, second=self.signum is not None)
