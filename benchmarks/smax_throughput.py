"""SMAX env steps per second: SMAXEnv (heuristic enemy included) with random valid ally actions.

One env step = one ``SMAXEnv.step`` of one env plus the ``get_obs``, ``get_state`` and
``get_avail_actions`` a runner calls after it; a batch step counts B env steps. Episodes that
end are restarted by a ``reset`` of the whole batch (not counted). Run single-threaded:

    cd src && OMP_NUM_THREADS=1 python ../benchmarks/smax_throughput.py
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from envs.smax.smax_env import SMAXEnv  # noqa: E402


def random_valid_actions(avail: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniform over the available actions of each agent: ``avail [B, N, A] -> [B, N]``."""
    scores = rng.random(avail.shape, dtype=np.float32) * avail
    return scores.argmax(axis=-1)


def measure(map_name: str, batch_size: int, min_seconds: float, seed: int = 0) -> float:
    """Env steps per second of ``map_name`` at ``batch_size``."""
    env = SMAXEnv(batch_size=batch_size, map_name=map_name)
    rng = np.random.default_rng(seed)
    env.reset(seed)
    steps, elapsed, episode = 0, 0.0, 0
    while elapsed < min_seconds:
        start = time.process_time()
        terminated = np.zeros(batch_size, dtype=bool)
        while not terminated.all():
            actions = random_valid_actions(env.get_avail_actions(), rng)
            _, terminated, _ = env.step(actions)
            env.get_obs()
            env.get_state()
            steps += batch_size
        elapsed += time.process_time() - start
        episode += 1
        env.reset(seed + episode)
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["3m", "2s3z", "27m_vs_30m"])
    parser.add_argument("--batch-sizes", nargs="+", type=int, default=[1, 8, 64, 256])
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum measured time per cell")
    args = parser.parse_args()
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("warning: OMP_NUM_THREADS is not 1; the numbers may use several threads", file=sys.stderr)
    header = "| map | " + " | ".join(f"B={b}" for b in args.batch_sizes) + " |"
    print(header)
    print("|" + "---|" * (len(args.batch_sizes) + 1))
    for map_name in args.maps:
        cells = [f"{measure(map_name, b, args.seconds):,.0f}" for b in args.batch_sizes]
        print(f"| {map_name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
