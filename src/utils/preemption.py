"""Graceful stop on SIGTERM, SIGINT and SIGHUP (what schedulers and Ctrl-C send).

In the training loop the first signal only sets ``StopRequest.signum``; the loop finishes its
current iteration, writes a checkpoint and raises Preempted (sacred records the run INTERRUPTED;
main.py exits EXIT_PREEMPTED). A second signal, or a first one outside the training loop (setup,
evaluation), aborts at once with Aborted (a KeyboardInterrupt, so sacred records INTERRUPTED too;
main.py exits 128 + the signal number).
"""
from __future__ import annotations

import logging
import signal
import threading
from types import FrameType

from sacred.utils import SacredInterrupt

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# sysexits.h EX_TEMPFAIL: "a temporary failure; retry", what a requeueing scheduler wants to see.
EXIT_PREEMPTED = 75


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
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None or not self.graceful:
            raise Aborted(signum, second=self.signum is not None)
        self.signum = signum
        logging.getLogger("diomix").warning(f"{signal.Signals(signum).name}: finishing this iteration, then writing "
                                            f"a checkpoint and stopping; send it again to abort at once")
