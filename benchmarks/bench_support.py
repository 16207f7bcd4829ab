"""Pieces shared by the benchmark scripts."""
from __future__ import annotations

import argparse
from typing import Any

from components.chunk_buffer import ChunkReplayBuffer


def fill_buffer(state: Any) -> None:
    """Fill ``state.buffer`` (a run from runs.builder.build_run) to capacity with copies of one freshly
    collected batch of training episodes, so that every stored byte is real data. A chunk buffer
    takes whole batches (one episode per env stream) until its ring is full."""
    batch = state.runner.run(test_mode=False)
    buffer = state.buffer
    while buffer.episodes_in_buffer < buffer.buffer_size:
        if isinstance(buffer, ChunkReplayBuffer):
            buffer.insert_episode_batch(batch)
        else:
            buffer.insert_episode_batch(batch[: min(batch.batch_size, buffer.buffer_size - buffer.episodes_in_buffer)])


def grid_arguments(parser: argparse.ArgumentParser, algs: str, envs: str, hidden: str) -> None:
    """The flags of the benchmarks that measure an alg x env x hidden grid, and the overrides."""
    parser.add_argument("--algs", default=algs, help="comma-separated config/algs names")
    parser.add_argument("--envs", default=envs, help="comma-separated config/envs names")
    parser.add_argument("--hidden", default=hidden, help="comma-separated rnn_hidden_dim values")
    parser.add_argument("overrides", nargs="*", help="extra key=value config overrides")
