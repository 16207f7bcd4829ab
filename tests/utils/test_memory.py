"""The memory check: the machine's MemAvailable and the memory cgroup's limit, whichever is less."""
from pathlib import Path

import pytest

from utils.memory import available_memory_bytes, cgroup_headroom

GIB = 2**30


def fake_proc(root: Path, cgroup_lines: str, mem_available_gib: float = 64) -> Path:
    proc = root / "proc"
    (proc / "self").mkdir(parents=True)
    (proc / "meminfo").write_text(f"MemTotal: 999 kB\nMemAvailable: {int(mem_available_gib * 2**20)} kB\n")
    (proc / "self" / "cgroup").write_text(cgroup_lines)
    return proc


def write_group(directory: Path, files: dict[str, str]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (directory / name).write_text(text + "\n")


def test_cgroup_v2_limit_binds_below_mem_available(tmp_path):
    proc = fake_proc(tmp_path, "0::/job/step\n")
    cgroup = tmp_path / "cgroup"
    write_group(cgroup / "job", {"memory.max": str(int(1.2 * GIB)), "memory.current": str(GIB // 5)})
    write_group(cgroup / "job" / "step", {"memory.max": "max", "memory.current": str(GIB // 5)})
    assert cgroup_headroom(proc, cgroup) == int(1.2 * GIB) - GIB // 5  # the parent's limit binds the child
    assert available_memory_bytes(proc, cgroup) == int(1.2 * GIB) - GIB // 5


def test_cgroup_v1_limit_and_unlimited(tmp_path):
    proc = fake_proc(tmp_path, "4:memory:/docker/abc\n3:cpu:/docker/abc\n", mem_available_gib=2)
    cgroup = tmp_path / "cgroup"
    write_group(cgroup / "memory" / "docker" / "abc", {"memory.limit_in_bytes": str(8 * GIB),
                                                       "memory.usage_in_bytes": str(GIB)})
    assert cgroup_headroom(proc, cgroup) == 7 * GIB
    assert available_memory_bytes(proc, cgroup) == 2 * GIB  # MemAvailable is the tighter one here
    write_group(cgroup / "memory" / "docker" / "abc", {"memory.limit_in_bytes": "9223372036854771712"})
    assert cgroup_headroom(proc, cgroup) is None


def test_a_12_gib_buffer_is_refused_in_a_1_2_gb_cgroup(tmp_path, monkeypatch):
    import utils.memory
    from preflight import check_components
    from utils.config import ConfigError, build_config

    proc = fake_proc(tmp_path, "0::/job\n")
    write_group(tmp_path / "cgroup" / "job", {"memory.max": str(1_200_000_000), "memory.current": "0"})
    monkeypatch.setattr(utils.memory, "PROC", proc)
    monkeypatch.setattr(utils.memory, "CGROUP_ROOT", tmp_path / "cgroup")
    config = build_config("qmix", "mpe_spread", ["buffer_size=500000"])
    with pytest.raises(ConfigError, match=r"'buffer_size': 500000 \w+ need .* but only 1.1 GiB are available"):
        check_components(config)
