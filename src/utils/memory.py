"""How much memory this process can still get, to refuse a replay buffer that cannot fit.

Two limits apply: the machine's (``MemAvailable`` of /proc/meminfo) and the memory cgroup's
(a container, a Slurm job, a systemd unit), whose OOM killer fires long before the machine runs
out. The cgroup limit is read for v2 (``memory.max`` - ``memory.current``) and v1
(``memory.limit_in_bytes`` - ``memory.usage_in_bytes``) on the process's cgroup and every
ancestor, since a parent's limit binds its children too.
"""
from __future__ import annotations

from pathlib import Path

PROC = Path("/proc")
CGROUP_ROOT = Path("/sys/fs/cgroup")
# cgroup v1 writes "no limit" as a huge number near 2**63, rounded down to a page.
V1_UNLIMITED = 2**60


def available_memory_bytes(proc: Path | None = None, cgroup_root: Path | None = None) -> int | None:
    """The smaller of the machine's available memory and the cgroup's headroom, in bytes;
    None where neither is known (``proc`` / ``cgroup_root``: PROC and CGROUP_ROOT, read at call time)."""
    proc, cgroup_root = proc or PROC, cgroup_root or CGROUP_ROOT
    known = [m for m in (meminfo_available(proc), cgroup_headroom(proc, cgroup_root)) if m is not None]
    return min(known) if known else None


def meminfo_available(proc: Path = PROC) -> int | None:
    """``MemAvailable`` of /proc/meminfo in bytes, or None where the kernel does not say."""
    try:
        for line in (proc / "meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def cgroup_headroom(proc: Path = PROC, cgroup_root: Path = CGROUP_ROOT) -> int | None:
    """The least ``limit - usage`` over this process's memory cgroup and its ancestors (bytes),
    or None without a memory limit."""
    try:
        lines = (proc / "self" / "cgroup").read_text().splitlines()
    except OSError:
        return None
    headrooms = []
    for line in lines:
        _, controllers, path = line.split(":", 2)
        if controllers == "":  # v2: the unified hierarchy
            files, base = ("memory.max", "memory.current"), cgroup_root
        elif "memory" in controllers.split(","):
            files, base = ("memory.limit_in_bytes", "memory.usage_in_bytes"), cgroup_root / "memory"
        else:
            continue
        group = base / path.lstrip("/")
        for directory in (group, *group.parents):
            headroom = _headroom(directory, *files)
            if headroom is not None:
                headrooms.append(headroom)
            if directory == base:
                break
    return min(headrooms) if headrooms else None


def _headroom(directory: Path, limit_file: str, usage_file: str) -> int | None:
    try:
        limit_text = (directory / limit_file).read_text().strip()
        if limit_text == "max":
            return None
        limit = int(limit_text)
        usage = int((directory / usage_file).read_text().strip())
    except (OSError, ValueError):
        return None
    return None if limit >= V1_UNLIMITED else max(limit - usage, 0)
