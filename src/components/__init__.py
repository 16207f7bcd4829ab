"""Replay buffer registry: config ``buffer_unit`` -> the buffer class that stores that unit."""
from __future__ import annotations

from types import SimpleNamespace

from components.chunk_buffer import ChunkReplayBuffer
from components.episode_buffer import ReplayBuffer

REGISTRY = {"episode": ReplayBuffer, "chunk": ChunkReplayBuffer}


def replay_row_length(config: dict, episode_limit: int) -> int:
    """Time slots per stored row: a padded episode (``episode``) or a chunk (``chunk``)."""
    if config["buffer_unit"] == "chunk":
        return config["chunk_length"] + 1
    return episode_limit + 1


def build_replay_buffer(args: SimpleNamespace, scheme: dict, groups: dict, preprocess: dict,
                        episode_limit: int) -> ReplayBuffer:
    """The run's replay buffer on the CPU, seeded by ``seed``: ``buffer_size`` rows of the unit
    ``buffer_unit`` names (chunks of ``chunk_length`` slots cut from each of the
    ``batch_size_run`` training envs' streams)."""
    if args.buffer_unit not in REGISTRY:
        raise ValueError(f"config key 'buffer_unit': unknown value '{args.buffer_unit}' (valid: {', '.join(REGISTRY)})")
    if args.buffer_unit == "chunk":
        return ChunkReplayBuffer(scheme, groups, args.buffer_size, args.chunk_length, episode_limit,
                                 args.batch_size_run, preprocess=preprocess, device="cpu", seed=args.seed)
    return ReplayBuffer(scheme, groups, args.buffer_size, episode_limit + 1, preprocess=preprocess, device="cpu",
                        seed=args.seed)
