"""Transforms applied to batch fields as they are written (PyMARL's preprocess)."""
from __future__ import annotations

import numpy as np
import torch


class OneHot:
    """Integer indices ``[..., 1]`` -> one-hot floats ``[..., out_dim]`` (a replay buffer
    recomputes it from the stored indices instead of storing it)."""

    def __init__(self, out_dim: int):
        self.out_dim = out_dim

    def transform(self, tensor: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(*tensor.shape[:-1], self.out_dim, dtype=torch.float32, device=tensor.device)
        out.scatter_(-1, tensor.long(), 1.0)
        return out

    def transform_array(self, array: np.ndarray) -> np.ndarray:
        """``transform`` for numpy arrays (the CPU write path of EpisodeBatch.update)."""
        return (array[..., :1] == np.arange(self.out_dim)).astype(np.float32)

    def infer_output_info(self, vshape: tuple[int, ...], dtype: torch.dtype) -> tuple[tuple[int, ...], torch.dtype]:
        return (self.out_dim,), torch.float32
