"""BackgroundCall: one function call in a thread of its own, joined like a function call."""
from __future__ import annotations

import threading
import time
from typing import Any, Callable


class BackgroundCall:
    """Starts ``fn(*args)`` in a thread at once; ``join()`` waits for it, re-raises what it raised
    (with its own traceback) and returns the seconds it ran."""

    def __init__(self, fn: Callable[..., Any], *args: Any):
        self._error: BaseException | None = None
        self._seconds = 0.0
        self._thread = threading.Thread(target=self._run, args=(fn, args), name=f"background-{fn.__name__}",
                                        daemon=True)
        self._thread.start()

    def _run(self, fn: Callable[..., Any], args: tuple) -> None:
        start = time.perf_counter()
        try:
            fn(*args)
        except BaseException as err:  # handed to the joining thread, which decides
            self._error = err
        finally:
            self._seconds = time.perf_counter() - start

    def join(self) -> float:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._seconds
