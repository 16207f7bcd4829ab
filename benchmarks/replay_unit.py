"""What one update trains on, per replay unit: time slots and transitions per sampled batch, and
transitions replayed per transition collected (at the config's ``train_every``).

Collects training episodes with the untrained policy (epsilon 1: random valid actions) into the
run's own buffer, then samples batches. Prints one table:

    python benchmarks/replay_unit.py --config=qmix --env-configs=smax_3m,smax_2s3z,mpe_spread --units=episode,chunk
"""
from __future__ import annotations

import argparse
import runpy
import tempfile
from pathlib import Path

import numpy as np
import torch

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py


def measure(alg: str, env_config: str, unit: str, episodes: int, samples: int) -> dict:
    """Mean slots and filled transitions per sampled batch of one run's buffer."""
    from runs.builder import build_run
    from utils.config import build_config
    from utils.logging import Logger, get_console_logger

    with tempfile.TemporaryDirectory() as results:
        config = build_config(alg, env_config, [f"buffer_unit={unit}", f"local_results_path={results}",
                                                "use_tensorboard=False", "torch_threads=1", "seed=0"])
        state = build_run(config, Logger(get_console_logger()), "replay_unit")
        lengths = []
        while state.runner.episode < episodes:
            batch = state.runner.run(test_mode=False)
            lengths += batch["filled"][:, :, 0].sum(1).tolist()
            state.buffer.insert_episode_batch(batch)
        slots, filled = [], []
        for _ in range(samples):
            sample = state.buffer.sample(config["batch_size"])
            slots.append(sample["filled"].shape[0] * sample["filled"].shape[1])
            filled.append(float(sample["filled"][:, :-1].sum()))
        state.runner.close_env()
    per_update = float(np.mean(filled))
    return {"alg": alg, "env": env_config, "unit": unit, "episode_length": float(np.mean(lengths)),
            "slots": float(np.mean(slots)), "transitions": per_update, "replay_ratio": per_update / config["train_every"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="qmix")
    parser.add_argument("--env-configs", default="smax_3m,mpe_spread")
    parser.add_argument("--units", default="episode,chunk")
    parser.add_argument("--episodes", type=int, default=400, help="training episodes collected before sampling")
    parser.add_argument("--samples", type=int, default=50)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print("| env | unit | mean episode length | time slots per batch | transitions per batch | replayed per collected |")
    print("|---|---|---|---|---|---|")
    for env_config in args.env_configs.split(","):
        for unit in args.units.split(","):
            row = measure(args.config, env_config, unit, args.episodes, args.samples)
            print(f"| {env_config} | {unit} | {row['episode_length']:.1f} | {row['slots']:.0f} | "
                  f"{row['transitions']:.0f} | {row['replay_ratio']:.2f} |")


if __name__ == "__main__":
    main()
