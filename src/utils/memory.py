"""How much memory this machine can still give, to refuse a replay buffer that cannot fit."""
from __future__ import annotations

from pathlib import Path


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of /proc/meminfo in bytes, or None where the kernel does not say."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None
