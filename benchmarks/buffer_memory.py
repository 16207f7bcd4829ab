"""Replay-buffer memory: bytes per stored transition and the peak RSS of a run whose buffer is full.

For each env config x observation storage (``buffer_obs_dtype``: float32, float16, uint8, or
units: the env's unit snapshot, obs and state rebuilt when a batch is read), in a fresh
process: builds the run (QMIX, the env config's own buffer_size: the paper's 3000 for SMAX),
fills the buffer to capacity with real collected episodes, times ``sample(batch_size)`` (median
of 5, after one untimed sample) and runs one gradient update, and reports the process's peak
RSS once the buffer is full and after the update, and the wall time of a sample and of the
update. A buffer that cannot fit in the memory available is reported as refused (the run would
refuse it too, before allocating). Prints one table:

    python benchmarks/buffer_memory.py --envs smax_3m,smax_2s3z,smax_27m_vs_30m --obs-dtypes float32,float16,uint8,units
"""
from __future__ import annotations

import argparse
import json
import resource
import runpy
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py


def measure(env_config: str, obs_dtype: str) -> dict:
    """One run's buffer bytes and peak RSS (call in a process of its own)."""
    from bench_support import fill_buffer
    from components.episode_buffer import storage_bytes
    from preflight import check_components
    from runs.builder import build_run
    from utils.config import ConfigError, build_config
    from utils.logging import Logger, get_console_logger

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as results:
        config = build_config("qmix", env_config, [f"buffer_obs_dtype={obs_dtype}", f"local_results_path={results}",
                                                   "use_tensorboard=False", "torch_threads=1"])
        try:
            check_components(config)
        except ConfigError as err:
            return {"refused": str(err)}
        state = build_run(config, Logger(get_console_logger()), "buffer_memory")
        buffer = state.buffer
        nbytes = storage_bytes(buffer.scheme, buffer.groups, buffer.preprocess, buffer.buffer_size, buffer.max_seq_length)
        fill_buffer(state)
        filled_peak = peak_rss_gib()
        buffer.sample(config["batch_size"])  # compiles the rebuild kernels, if any
        sample_times = []
        for _ in range(5):
            tick = time.perf_counter()
            batch = buffer.sample(config["batch_size"])
            sample_times.append(time.perf_counter() - tick)
            del batch
        batch = buffer.sample(config["batch_size"])
        tick = time.perf_counter()
        state.learner.train(batch, state.runner.t_env)
        update_s = time.perf_counter() - tick
        state.runner.close_env()
    return {
        "buffer_size": buffer.buffer_size,
        "bytes_per_transition": nbytes / (buffer.buffer_size * buffer.max_seq_length),
        "buffer_gib": nbytes / 2**30,
        "filled_peak_gib": filled_peak,
        "peak_rss_gib": peak_rss_gib(),
        "sample_s": statistics.median(sample_times),
        "update_s": update_s,
    }


def peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 2**30


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="smax_3m,smax_2s3z,smax_27m_vs_30m", help="comma-separated config/envs names")
    parser.add_argument("--obs-dtypes", default="float32,float16,uint8,units", help="comma-separated buffer_obs_dtype values")
    parser.add_argument("--one", nargs=2, metavar=("ENV", "DTYPE"), help=argparse.SUPPRESS)
    cli = parser.parse_args()
    if cli.one:
        print(json.dumps(measure(*cli.one)))
        return
    print(f"{'env':<18} {'obs dtype':<9} {'buffer':>6} {'bytes/transition':>16} {'buffer GiB':>10} {'RSS filled':>10} "
          f"{'RSS +update':>11} {'sample s':>8} {'update s':>8}")
    for env in cli.envs.split(","):
        for dtype in cli.obs_dtypes.split(","):
            out = subprocess.run([sys.executable, __file__, "--one", env, dtype], capture_output=True, text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            if "refused" in row:
                print(f"{env:<18} {dtype:<9} refused: {row['refused']}")
                continue
            print(f"{env:<18} {dtype:<9} {row['buffer_size']:>6} {row['bytes_per_transition']:>16,.0f} "
                  f"{row['buffer_gib']:>10.2f} {row['filled_peak_gib']:>10.2f} {row['peak_rss_gib']:>11.2f} "
                  f"{row['sample_s']:>8.3f} {row['update_s']:>8.3f}")


if __name__ == "__main__":
    main()
