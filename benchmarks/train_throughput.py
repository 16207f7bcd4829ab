"""Env steps per second of the whole training loop (collection + updates), per alg x env x hidden.

Runs each combination in-process at the configs' own cadence (batch_size_run envs, one update
per train_every env steps, batch_size episodes per update) for --steps env steps, without
tests, checkpoints or TensorBoard, and prints one table:

    python benchmarks/train_throughput.py --algs qmix,diomix --envs mpe_spread,smax_3m --hidden 64,256
"""
from __future__ import annotations

import argparse
import runpy
import tempfile
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from bench_support import grid_arguments  # noqa: E402
from utils.seeding import seed_everything  # noqa: E402
from run import run  # noqa: E402
from utils.config import build_config  # noqa: E402


def measure(alg: str, env: str, hidden: int, steps: int, threads: int, extra: list[str]) -> dict[str, float]:
    """One short training run; returns env_steps_per_s, collect_seconds, train_seconds."""
    with tempfile.TemporaryDirectory() as results:
        config = build_config(alg, env, [
            f"t_max={steps}", f"rnn_hidden_dim={hidden}", f"test_interval={10 * steps}", "test_nepisode=1",
            f"log_interval={10 * steps}", "save_model=False", "use_tensorboard=False",
            f"torch_threads={threads}", f"local_results_path={results}", *extra,
        ])
        seed_everything(config["seed"])
        return run(None, config)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    grid_arguments(parser, algs="qmix", envs="mpe_spread", hidden="64")
    parser.add_argument("--steps", type=int, default=20000, help="env steps per measurement")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (torch_threads)")
    cli = parser.parse_args()

    rows = []
    for env in cli.envs.split(","):
        for alg in cli.algs.split(","):
            for hidden in (int(h) for h in cli.hidden.split(",")):
                stats = measure(alg, env, hidden, cli.steps, cli.threads, cli.overrides)
                rows.append((alg, env, hidden, stats["env_steps_per_s"], stats["collect_seconds"], stats["train_seconds"]))
    print(f"\n{'alg':<12} {'env':<14} {'hidden':>6} {'env steps/s':>12} {'collect s':>10} {'train s':>8}")
    for alg, env, hidden, sps, collect, train in rows:
        print(f"{alg:<12} {env:<14} {hidden:>6} {sps:>12.0f} {collect:>10.1f} {train:>8.1f}")


if __name__ == "__main__":
    main()
