"""One writer per run: an exclusive ``flock`` on ``results/models/<token>/.lock``.

The kernel drops an flock when the process holding it dies (also by SIGKILL or the OOM killer),
so the lock of a dead process never blocks; the pid written into the file only names the holder.
``holder_error`` asks whether another process holds a lock, without taking it or creating anything.
"""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from utils.checkpoint import CheckpointError

LOCK_FILE = ".lock"
# Locks this process holds: resolved directory -> (file descriptor, nesting depth). main.py takes
# the lock of a run whose token it knows (a resume's, a sweep's) before sacred starts and run.py
# takes it again for the run; a second flock on a new descriptor would conflict with our own, so
# the lock is re-entrant here.
_held: dict[Path, list[int]] = {}


class RunLockedError(CheckpointError):
    """Another live process writes this run's checkpoints."""


@contextmanager
def run_lock(models_dir: Path) -> Iterator[Path]:
    """Hold the lock of ``models_dir`` (created if missing) for the ``with`` block; raises
    RunLockedError naming the directory and the holder's pid when another process holds it."""
    path = Path(models_dir).resolve()
    if path in _held:
        _held[path][1] += 1
    else:
        path.mkdir(parents=True, exist_ok=True)
        fd = os.open(path / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            refusal = locked_error(path, fd)
            os.close(fd)
            raise refusal from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _held[path] = [fd, 1]
    try:
        yield path
    finally:
        _held[path][1] -= 1
        if _held[path][1] == 0:
            os.close(_held.pop(path)[0])  # closing the last descriptor releases the flock


def locked_error(path: Path, fd: int) -> RunLockedError:
    """The refusal of a writer of ``path``, whose lock file ``fd`` another process holds (naming its pid)."""
    holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
    return RunLockedError(f"{path} is in use by another run (pid {holder}, {path / LOCK_FILE}); two writers "
                          f"would overwrite each other's checkpoints: wait for it to end or stop it")


def holder_error(models_dir: Path) -> RunLockedError | None:
    """The RunLockedError naming the holder when another process holds the lock of ``models_dir``,
    else None. Creates nothing: a folder without a lock file is no run's."""
    path = Path(models_dir).resolve()
    if path in _held:
        return None
    try:
        fd = os.open(path / LOCK_FILE, os.O_RDONLY)  # flock needs no write access
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return locked_error(path, fd)
    finally:
        os.close(fd)  # also releases the flock when it was free
    return None
