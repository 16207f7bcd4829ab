"""What bounds a gradient update: its FLOPs, its time, and the FLOP/s it reaches against this CPU.

For each alg x env x hidden (the configs' own rows, so the paper configs train on 32 chunks
of 128 steps): builds the run, fills a small replay buffer with collected data, counts the FLOPs
of one update (``torch.utils.flop_counter``: matmuls, forward and backward, of the online and
target networks and the mixers), times ``--updates`` updates (median, one torch thread) and
prints the achieved GFLOP/s next to two ceilings: a large single-thread float32 matmul measured
here, and the nominal single-core peak (clock x FLOP per cycle: 64 for AVX-512 with two FMA
units). One table:

    python benchmarks/update_flops.py --algs qmix,diomix --envs smax_3m --hidden 64,256
"""
from __future__ import annotations

import argparse
import runpy
import statistics
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from bench_support import fill_buffer, grid_arguments  # noqa: E402
from runs.builder import build_run  # noqa: E402
from utils.config import build_config  # noqa: E402
from utils.logging import Logger, get_console_logger  # noqa: E402
from utils.seeding import seed_everything  # noqa: E402


def matmul_gflops(size: int = 1024, repeats: int = 20) -> float:
    """Single-thread float32 GFLOP/s of a ``size`` x ``size`` matmul (best of ``repeats``)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - start)
    return 2 * size ** 3 / best / 1e9


def nominal_peak_gflops(flops_per_cycle: int) -> float:
    """Clock (``cpu MHz`` of /proc/cpuinfo) x ``flops_per_cycle``, in GFLOP/s for one core."""
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("cpu MHz"):
            return float(line.split(":")[1]) * 1e6 * flops_per_cycle / 1e9
    return float("nan")


def measure(alg: str, env: str, hidden: int, updates: int, extra: list[str]) -> dict[str, float]:
    """FLOPs of one update and the median seconds per update."""
    with tempfile.TemporaryDirectory() as results:
        config = build_config(alg, env, [f"rnn_hidden_dim={hidden}", "buffer_size=64", "use_tensorboard=False",
                                         "torch_threads=1", f"local_results_path={results}", *extra])
        seed_everything(config["seed"])
        job = build_run(config, Logger(get_console_logger()), token="flops")
        fill_buffer(job)
        batches = [job.buffer.sample(config["batch_size"]) for _ in range(updates + 1)]
        job.learner.train(batches[0], 1)
        counter = FlopCounterMode(display=False)
        with counter:
            job.learner.train(batches[1], 2)
        seconds = []
        for i, batch in enumerate(batches[1:]):
            start = time.perf_counter()
            job.learner.train(batch, 3 + i)
            seconds.append(time.perf_counter() - start)
        slots = int(batches[1]["filled"].sum())
        return {"flops": counter.get_total_flops(), "seconds": statistics.median(seconds), "slots": slots,
                "rows": batches[1].batch_size, "row_length": batches[1].max_seq_length}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    grid_arguments(parser, algs="qmix,diomix", envs="smax_3m", hidden="64,256")
    parser.add_argument("--updates", type=int, default=10, help="timed updates per row")
    parser.add_argument("--flops-per-cycle", type=int, default=64, help="float32 FLOP per cycle of one core")
    cli = parser.parse_args()
    torch.set_num_threads(1)

    rows = [(alg, env, hidden, measure(alg, env, hidden, cli.updates, cli.overrides)) for env in cli.envs.split(",")
            for alg in cli.algs.split(",") for hidden in (int(h) for h in cli.hidden.split(","))]
    sgemm, peak = matmul_gflops(), nominal_peak_gflops(cli.flops_per_cycle)
    print(f"\nceilings, one core: 1024^3 float32 matmul {sgemm:.1f} GFLOP/s; nominal peak {peak:.1f} GFLOP/s "
          f"({cli.flops_per_cycle} FLOP/cycle)")
    print(f"{'alg':<10} {'env':<16} {'hidden':>6} {'batch':>12} {'filled':>7} {'GFLOP/update':>12} {'s/update':>9} "
          f"{'GFLOP/s':>8} {'of matmul':>9} {'of peak':>8}")
    for alg, env, hidden, m in rows:
        rate = m["flops"] / m["seconds"] / 1e9
        print(f"{alg:<10} {env:<16} {hidden:>6} {m['rows']:>5} x {m['row_length']:<4} {m['slots']:>7} {m['flops'] / 1e9:>12.2f} "
              f"{m['seconds']:>9.3f} {rate:>8.1f} {rate / sgemm:>9.0%} {rate / peak:>8.0%}")


if __name__ == "__main__":
    main()
