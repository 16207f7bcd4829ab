"""Helpers of the hardening tests: real small filesystems (root only: `mount -t tmpfs`) and
filling one up, a process that holds a run's lock, and a pickle whose unpickling runs a command."""
from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

# What a helper process (python -c) runs first, by its path, to import the project (src/bootstrap.py).
BOOTSTRAP = Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"


@contextmanager
def mounted_tmpfs(path: Path, size_kib: int, readonly: bool = False) -> Iterator[Path]:
    """A tmpfs of ``size_kib`` KiB mounted at ``path`` for the ``with`` block (the test is
    skipped where this machine does not allow mounting)."""
    path.mkdir(parents=True, exist_ok=True)
    options = f"size={size_kib}k" + (",ro" if readonly else "")
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mount.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=True)


def fill_disk(directory: Path) -> None:
    """Write zeros into ``directory/filler`` until its filesystem has no space left (ENOSPC)."""
    block = bytes(4096)
    with open(directory / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(block)
        except OSError as err:
            if err.errno != errno.ENOSPC:
                raise


def wait_for(path: Path, timeout_s: float = 60) -> bool:
    """Poll until ``path`` exists (a subprocess's signal that it got where the test needs it)."""
    deadline = time.time() + timeout_s
    while not path.exists() and time.time() < deadline:
        time.sleep(0.01)
    return path.exists()


LOCK_HOLDER = """
import runpy, sys, time
runpy.run_path(sys.argv[1])
from pathlib import Path
from runs.lock import run_lock

with run_lock(Path(sys.argv[2])):
    Path(sys.argv[3]).touch()
    time.sleep(120)
"""


def start_lock_holder(models: Path, tmp_path: Path) -> subprocess.Popen:
    """Another process that holds the lock of ``models`` until it is killed."""
    ready = tmp_path / "holding"
    proc = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER, str(BOOTSTRAP), str(models), str(ready)])
    assert wait_for(ready), "the holder never took the lock"
    return proc


class Payload:
    """Unpickling this runs ``touch <marker>``: what a hostile checkpoint would do."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


SLOW_WRITER = """
import runpy, sys, time
runpy.run_path(sys.argv[1])
from pathlib import Path
from utils.checkpoint import write_checkpoint_dir

def slow(directory):
    (directory / "learner.pt").write_bytes(b"new")
    Path(sys.argv[4]).touch()
    time.sleep(60)

write_checkpoint_dir(Path(sys.argv[2]), int(sys.argv[3]), slow, keep=3)
"""


def sigkill_mid_checkpoint(models: Path, t_env: int, tmp_path: Path) -> None:
    """Start a process that writes checkpoint ``t_env`` of ``models`` and SIGKILL it mid-write."""
    started = tmp_path / "writing"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(BOOTSTRAP), str(models), str(t_env), str(started)])
    wait_for(started)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert started.exists(), "the writer never started"
