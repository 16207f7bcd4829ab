"""Compile cost of the SMAX kernels: a first start with an empty numba cache, then a second start.

Each start is a fresh interpreter that imports the env, builds it and plays one episode of each
map given (every kernel the training path calls: reset, step, observations, avail masks, world
state, heuristic), timed from before the import. The cache folder is a fresh temporary
``NUMBA_CACHE_DIR``, so the first start compiles everything, as on a fresh clone:

    .venv/bin/python benchmarks/smax_compile_cost.py
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START = """
import runpy, time
start = time.perf_counter()
runpy.run_path({bootstrap!r})
import numpy as np
from envs.smax.smax_env import SMAXEnv
imported = time.perf_counter()
for map_name in {maps!r}:
    env = SMAXEnv(batch_size=4, map_name=map_name)
    env.reset(0)
    rng = np.random.default_rng(0)
    terminated = np.zeros(4, dtype=bool)
    while not terminated.all():
        avail = env.get_avail_actions()
        _, terminated, _ = env.step((rng.random(avail.shape) * avail).argmax(-1))
        env.get_obs(), env.get_state()
print(imported - start, time.perf_counter() - start)
"""


def start(cache_dir: str, maps: list[str]) -> tuple[float, float, float]:
    """``(import seconds, import + first episodes seconds, CPU seconds)`` of one fresh
    interpreter (wall clock inside it; CPU time: user + system of the whole process)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, OMP_NUM_THREADS="1")
    code = START.format(bootstrap=str(ROOT / "src" / "bootstrap.py"), maps=maps)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    imported, total = (float(x) for x in out.split())
    return imported, total, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["3m"])
    args = parser.parse_args()
    print(f"load {os.getloadavg()[0]:.2f}; wall seconds from interpreter start (import, then one episode of "
          f"{args.maps}), and the CPU seconds of that interpreter")
    print("| start | import (s) | import + first episode (s) | CPU time of the process (s) |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache_dir:
        for label in ("first (empty cache: compiles)", "second (cached)"):
            imported, total, cpu = start(cache_dir, args.maps)
            print(f"| {label} | {imported:.2f} | {total:.2f} | {cpu:.2f} |", flush=True)


if __name__ == "__main__":
    main()
