"""Time and size of one full-state checkpoint (networks, optimiser, replay buffer, RNGs).

Builds a run from the configs (default: QMIX on smax_3m with the paper's buffer_size 3000),
fills its replay buffer to capacity with copies of freshly collected episodes, then writes a
checkpoint with run.save_run_checkpoint and loads it back, and prints one table:

    python benchmarks/checkpoint_cost.py --config=qmix --env-config=smax_3m
"""
from __future__ import annotations

import argparse
import runpy
import tempfile
import time
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from bench_support import fill_buffer  # noqa: E402
from runs.builder import build_run  # noqa: E402
from runs.checkpoints import load_run_checkpoint, save_run_checkpoint  # noqa: E402
from utils.config import build_config  # noqa: E402
from utils.logging import Logger, get_console_logger  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="qmix")
    parser.add_argument("--env-config", default="smax_3m")
    parser.add_argument("overrides", nargs="*", help="extra key=value config overrides")
    cli = parser.parse_args()
    with tempfile.TemporaryDirectory() as results:
        config = build_config(cli.config, cli.env_config, [f"local_results_path={results}", "use_tensorboard=False",
                                                          *cli.overrides])
        state = build_run(config, Logger(get_console_logger()), "checkpoint_cost")
        fill_buffer(state)
        start = time.perf_counter()
        path = save_run_checkpoint(state)
        save_s = time.perf_counter() - start
        start = time.perf_counter()
        load_run_checkpoint(state, path)
        load_s = time.perf_counter() - start
        sizes = {f.name: f.stat().st_size for f in path.iterdir()}
        state.runner.close_env()
    print(f"\n{cli.config} on {cli.env_config}: buffer {state.buffer.episodes_in_buffer} episodes x "
          f"{state.buffer.max_seq_length} slots")
    print(f"{'file':<12} {'MiB':>10}")
    for name, size in sorted(sizes.items()):
        print(f"{name:<12} {size / 2**20:>10.1f}")
    print(f"{'total':<12} {sum(sizes.values()) / 2**20:>10.1f}")
    print(f"save {save_s:.2f} s, load {load_s:.2f} s")


if __name__ == "__main__":
    main()
