"""SMAX env steps per second: SMAXEnv (heuristic enemy included) with random valid ally actions.

One env step = one ``SMAXEnv.step`` of one env plus the ``get_obs``, ``get_state`` and
``get_avail_actions`` a runner calls after it; a batch step counts B env steps. Episodes that
end are restarted by a ``reset`` of the whole batch (not counted). The compiled kernels are
warmed up (loaded from numba's disk cache, or compiled) before anything is timed. Run
single-threaded:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/smax_throughput.py
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/smax_throughput.py --maps 3m --batch-sizes 8 --clock wall --json

``--clock process`` (default) counts this process's CPU time, which a busy machine disturbs
less; ``--clock wall`` counts wall time. ``--json`` prints both rates of every cell.
"""
from __future__ import annotations

import argparse
import json
import os
import runpy
import sys
import time
from pathlib import Path

import numpy as np

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from envs.smax.smax_env import SMAXEnv  # noqa: E402

CLOCKS = {"process": time.process_time, "wall": time.perf_counter}


def random_valid_actions(avail: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniform over the available actions of each agent: ``avail [B, N, A] -> [B, N]``."""
    scores = rng.random(avail.shape, dtype=np.float32) * avail
    return scores.argmax(axis=-1)


def measure(map_name: str, batch_size: int, min_seconds: float, seed: int = 0, clock: str = "process") -> dict[str, float]:
    """Env steps per second of ``map_name`` at ``batch_size`` by each clock of ``CLOCKS``
    (after one untimed episode); ``clock`` decides when ``min_seconds`` are reached."""
    env = SMAXEnv(batch_size=batch_size, map_name=map_name)
    rng = np.random.default_rng(seed)
    steps, episode = 0, 0
    elapsed = dict.fromkeys(CLOCKS, 0.0)
    warm = False
    while elapsed[clock] < min_seconds:
        env.reset(seed + episode)
        start = {name: now() for name, now in CLOCKS.items()}
        terminated = np.zeros(batch_size, dtype=bool)
        batch_steps = 0
        while not terminated.all():
            actions = random_valid_actions(env.get_avail_actions(), rng)
            _, terminated, _ = env.step(actions)
            env.get_obs()
            env.get_state()
            batch_steps += 1
        if warm:
            for name, now in CLOCKS.items():
                elapsed[name] += now() - start[name]
            steps += batch_size * batch_steps
        warm = True
        episode += 1
    return {name: steps / seconds for name, seconds in elapsed.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["3m", "2s3z", "27m_vs_30m"])
    parser.add_argument("--batch-sizes", nargs="+", type=int, default=[1, 8, 64, 256])
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum measured time per cell")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="process")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object {map: {B: {clock: steps/s}}} with both clocks")
    args = parser.parse_args()
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("warning: OMP_NUM_THREADS is not 1; the numbers may use several threads", file=sys.stderr)
    if args.json:
        rates = {m: {b: measure(m, b, args.seconds, clock=args.clock) for b in args.batch_sizes} for m in args.maps}
        print(json.dumps(rates))
        return
    print(f"env steps/s ({args.clock} time, >= {args.seconds:g} s per cell, load {os.getloadavg()[0]:.2f})")
    print("| map | " + " | ".join(f"B={b}" for b in args.batch_sizes) + " |")
    print("|" + "---|" * (len(args.batch_sizes) + 1))
    for map_name in args.maps:
        cells = [f"{measure(map_name, b, args.seconds, clock=args.clock)[args.clock]:,.0f}" for b in args.batch_sizes]
        print(f"| {map_name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
