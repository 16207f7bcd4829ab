"""The compiled kernels: cached to disk, GIL released, and a cache folder even in a read-only tree."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

from envs.smax import env_kernels, heuristic_kernel, jit, observation_kernels, world_kernels

SRC = Path(__file__).resolve().parents[3] / "src"


def kernels() -> list[CPUDispatcher]:
    modules = (world_kernels, observation_kernels, heuristic_kernel, env_kernels)
    return [f for m in modules for f in vars(m).values() if isinstance(f, CPUDispatcher)]


def test_every_kernel_is_cached_and_releases_the_gil():
    found = kernels()
    assert {"step_batch", "push_batch", "observe_batch", "world_state_batch", "heuristic_batch", "env_step_batch"} <= {
        f.py_func.__name__ for f in found}
    stamp = jit.core_stamp()
    for f in found:
        assert f.targetoptions.get("nogil") is True, f.py_func.__name__
        assert not isinstance(f._cache, NullCache), f.py_func.__name__
        # keyed on every kernel file: a change to a callee's file invalidates its callers too
        assert f._cache._cache_file._source_stamp == stamp, f.py_func.__name__


def test_the_cache_key_changes_with_any_kernel_file(tmp_path, monkeypatch):
    for name in ("jit.py", "world_kernels.py", "heuristic_kernel.py"):
        (tmp_path / name).write_text("x = 1\n")
    monkeypatch.setattr(jit, "__file__", str(tmp_path / "jit.py"))
    monkeypatch.setattr(jit, "_HERE", tmp_path)
    before = jit.core_stamp()
    (tmp_path / "heuristic_kernel.py").write_text("x = 2\n")
    assert jit.core_stamp() != before


def test_the_cache_falls_back_to_a_temporary_folder_only_when_nothing_is_writable(monkeypatch):
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.setattr(jit, "_writable", lambda folder: False)
    fallback = jit._fallback_cache_dir()
    assert fallback is not None and fallback.name.startswith("diomix-numba-cache")
    monkeypatch.setattr(jit, "_writable", lambda folder: True)
    assert jit._fallback_cache_dir() is None
    monkeypatch.setattr(numba.config, "CACHE_DIR", "/somewhere")
    monkeypatch.setattr(jit, "_writable", lambda folder: False)
    assert jit._fallback_cache_dir() is None  # NUMBA_CACHE_DIR is the user's choice


def test_a_read_only_tree_and_home_compile_into_the_temporary_cache(tmp_path):
    # __pycache__ is a file and HOME lies under a file: nothing numba would pick is writable,
    # even for root (for whom permission bits do not stop writes)
    tree = tmp_path / "src"
    shutil.copytree(SRC / "envs", tree / "envs", ignore=shutil.ignore_patterns("__pycache__"))
    (tree / "envs" / "smax" / "__pycache__").write_text("not a folder")
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(tree), HOME="/dev/null/home", XDG_CACHE_HOME="/dev/null/cache", TMPDIR=str(temp))
    code = ("import numpy as np, numba\n"
            "from envs.smax.world_kernels import push_batch\n"
            "pos = np.zeros((1, 2, 2), np.float32); pos[0, 1, 0] = 0.1\n"
            "push_batch(pos, np.ones((1, 2), bool), np.zeros((1, 2), np.uint8), np.ones((6, 6), np.float32))\n"
            "assert pos[0, 1, 0] > 1.0\n"
            "print(numba.config.CACHE_DIR)\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    cache_dir = Path(out.stdout.strip())
    assert cache_dir.parent == temp
    assert any(cache_dir.rglob("world_kernels.push_batch-*.nbi"))

