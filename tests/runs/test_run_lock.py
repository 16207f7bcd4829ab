"""One writer per run directory; the lock of a dead process never blocks."""
import os
import signal

import pytest

from hardening_support import start_lock_holder
from runs.lock import LOCK_FILE, RunLockedError, holder_error, run_lock


def test_a_second_writer_is_refused_and_a_dead_holder_does_not_block(tmp_path):
    models = tmp_path / "models" / "tok"
    holder = start_lock_holder(models, tmp_path)
    try:
        with pytest.raises(RunLockedError, match=rf"{models} is in use by another run \(pid {holder.pid}"):
            with run_lock(models):
                pass
    finally:
        os.kill(holder.pid, signal.SIGKILL)  # as the OOM killer would: no cleanup runs
        holder.wait()
    assert (models / LOCK_FILE).is_file()  # the stale lock file is still there ...
    with run_lock(models):  # ... and does not block
        with run_lock(models):  # re-entrant within one process (main.py, then run.py)
            assert (models / LOCK_FILE).read_text() == f"{os.getpid()}\n"


def test_holder_error_names_the_holder_and_creates_nothing(tmp_path):
    models = tmp_path / "models" / "tok"
    assert holder_error(models) is None and not models.exists()  # no lock file: no run's
    holder = start_lock_holder(models, tmp_path)
    try:
        assert f"is in use by another run (pid {holder.pid}" in str(holder_error(models))
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert holder_error(models) is None
    with run_lock(models):
        assert holder_error(models) is None  # this process's own lock
