"""Random draws for a batch of envs: one shared Generator, or one stream per env.

Every SMAX draw is a fixed-size block of U[0, 1) float32 values per env and per call, whatever
the state, so the streams are laid out the same way in every episode:
  - a ``numpy.random.Generator``: the block ``[B, *shape]`` is drawn in one call;
  - ``EnvStreams`` (one Generator per env): env b's block is the next values of generator b,
    so env b's episode does not depend on the batch it runs in (batch consistency).
"""
from __future__ import annotations

import math
from typing import Sequence, Union

import numpy as np


class EnvStreams:
    """B per-env generators read through a per-env buffer (refilled ``max(chunk, 4 * block)`` values at once).

    Drawing float32 values from a numpy Generator gives the same sequence whatever the chunking,
    so the buffer only saves calls: env b always reads generator b's stream in order.
    """

    def __init__(self, generators: Sequence[np.random.Generator], chunk: int = 2048) -> None:
        self.generators = list(generators)
        self.chunk = int(chunk)
        self._buffer = np.empty((len(self.generators), 0), dtype=np.float32)
        self._pos = 0

    @classmethod
    def from_seed(cls, seed: int | None, batch_size: int, chunk: int = 2048) -> EnvStreams:
        """B streams spawned from ``numpy.random.default_rng(seed)``; stream b depends on seed and b only."""
        return cls(np.random.default_rng(seed).spawn(batch_size), chunk)

    def __len__(self) -> int:
        return len(self.generators)

    def draw(self, shape: tuple[int, ...]) -> np.ndarray:
        """The next ``prod(shape)`` values of every stream, as ``[B, *shape]`` float32."""
        size = math.prod(shape)
        if self._pos + size > self._buffer.shape[1]:
            # refill with at least a few blocks of this size, so large blocks (big maps) do not
            # call every generator on every draw; the values read are the same whatever the size.
            # A new buffer each time: blocks handed out before stay valid
            left = self._buffer.shape[1] - self._pos
            buffer = np.empty((len(self.generators), left + max(self.chunk, 4 * size)), dtype=np.float32)
            buffer[:, :left] = self._buffer[:, self._pos:]
            for row, generator in zip(buffer, self.generators):
                generator.random(dtype=np.float32, out=row[left:])
            self._buffer, self._pos = buffer, 0
        out = self._buffer[:, self._pos : self._pos + size]
        self._pos += size
        return out.reshape((len(self.generators), *shape))


RNG = Union[np.random.Generator, EnvStreams]


def uniform(rng: RNG, batch_size: int, shape: tuple[int, ...]) -> np.ndarray:
    """U[0, 1) float32 of shape ``[batch_size, *shape]``."""
    if isinstance(rng, np.random.Generator):
        return rng.random((batch_size, *shape), dtype=np.float32)
    if not isinstance(rng, EnvStreams):
        raise TypeError(f"rng must be a numpy.random.Generator or EnvStreams, got {type(rng).__name__}")
    if len(rng) != batch_size:
        raise ValueError(f"got {len(rng)} per-env streams for a batch of {batch_size} envs")
    return rng.draw(shape)
