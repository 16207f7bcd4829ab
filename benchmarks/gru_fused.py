"""The agents' GRU over the learner's rows: today's path (``run_gru``, ``gru_impl: nn``) against the
fused autograd Function (``gru_impl: fused``, modules/gru_function.py).

Rows x steps default to [96, 129]: 32 chunks x 3 agents of chunk_length 128 + 1 slots; the input
dim is the hidden dim (the agent's fc1 output). Two kinds of rows: ``chunk``, an episode start
every 20-60 steps (today's path: its step loop), and ``episode``, a start at t = 0 only (today's
path: nn.GRU's own kernel). Times the online network's forward + backward (upstream gradient on
the outputs, as the TD loss gives) and the target network's forward without grad: median of
--reps after --warmup calls. Prints one table:

    python benchmarks/gru_fused.py --hidden 64,256 --threads 1
"""
from __future__ import annotations

import argparse
import runpy
import statistics
import time
from pathlib import Path
from typing import Callable

import torch
import torch.nn as nn

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from modules.gru import run_gru  # noqa: E402
from modules.init import init_gru_  # noqa: E402


def episode_starts(rows: int, steps: int, kind: str, generator: torch.Generator) -> torch.Tensor:
    """``[rows, steps]`` 0/1: ``episode`` rows start at t = 0 only; ``chunk`` rows are cut from a
    stream of 20-60 step episodes at a random phase."""
    starts = torch.zeros(rows, steps)
    if kind == "episode":
        starts[:, 0] = 1
        return starts
    for row in range(rows):
        t = int(torch.randint(0, 60, (), generator=generator))
        while t < steps:
            starts[row, t] = 1
            t += int(torch.randint(20, 61, (), generator=generator))
    return starts


def median_seconds(fn: Callable[[], None], reps: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    seconds = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds)


def measure(rows: int, steps: int, hidden: int, kind: str, impl: str, reps: int, warmup: int) -> tuple[float, float]:
    """Median seconds of (forward + backward, forward without grad) of one ``impl``."""
    generator = torch.Generator().manual_seed(0)
    rnn = nn.GRU(hidden, hidden, batch_first=True)
    init_gru_(rnn)
    x = torch.randn(rows, steps, hidden, generator=generator).requires_grad_()
    h0 = torch.zeros(1, rows, hidden)
    starts = episode_starts(rows, steps, kind, generator)
    d_out = torch.randn(rows, steps, hidden, generator=generator)

    def train_step() -> None:
        x.grad = None
        rnn.zero_grad(set_to_none=True)
        out, _ = run_gru(rnn, x, h0, starts, impl)
        out.backward(d_out)

    def target_forward() -> None:
        with torch.no_grad():
            run_gru(rnn, x, h0, starts, impl)

    return median_seconds(train_step, reps, warmup), median_seconds(target_forward, reps, warmup)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=96)
    parser.add_argument("--steps", type=int, default=129)
    parser.add_argument("--hidden", default="64,256", help="comma-separated hidden dims")
    parser.add_argument("--kinds", default="chunk,episode", help="comma-separated row kinds: chunk | episode")
    parser.add_argument("--reps", type=int, default=20, help="timed calls per figure")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    cli = parser.parse_args()
    torch.set_num_threads(cli.threads)
    print(f"{cli.rows} rows x {cli.steps} steps, {cli.threads} thread(s), median of {cli.reps}: ms per call")
    print("| hidden | rows | fwd+bwd nn | fwd+bwd fused | nn / fused "
          "| fwd no-grad nn | fwd no-grad fused | nn / fused |")
    print("|---|---|---|---|---|---|---|---|")
    for hidden in (int(h) for h in cli.hidden.split(",")):
        for kind in cli.kinds.split(","):
            (train_nn, fwd_nn), (train_fused, fwd_fused) = (
                measure(cli.rows, cli.steps, hidden, kind, impl, cli.reps, cli.warmup) for impl in ("nn", "fused"))
            print(f"| {hidden} | {kind} | {1e3 * train_nn:.2f} | {1e3 * train_fused:.2f} "
                  f"| {train_nn / train_fused:.2f} | {1e3 * fwd_nn:.2f} | {1e3 * fwd_fused:.2f} "
                  f"| {fwd_nn / fwd_fused:.2f} |")


if __name__ == "__main__":
    main()
