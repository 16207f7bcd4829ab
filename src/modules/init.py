"""Weight initialisation matching JaxMARL's flax baselines (orthogonal dense, LeCun/orthogonal GRU)."""
from __future__ import annotations

import math

import torch
import torch.nn as nn

# Standard deviation of a standard normal truncated to [-2, 2]; flax's truncated LeCun normal
# divides by it so that the truncated samples keep variance 1 / fan_in.
_TRUNC_STD = 0.87962566103423978


def orthogonal_linear_(layer: nn.Linear, gain: float) -> None:
    """Orthogonal kernel with ``gain``, zero bias."""
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)


def lecun_normal_(weight: torch.Tensor) -> None:
    """flax's default kernel init: truncated normal with variance 1 / fan_in (``weight [out, in]``)."""
    std = math.sqrt(1.0 / weight.shape[1]) / _TRUNC_STD
    nn.init.trunc_normal_(weight, std=std, a=-2 * std, b=2 * std)


def lecun_linear_(layer: nn.Linear) -> None:
    """flax ``Dense`` defaults: LeCun normal kernel, zero bias."""
    lecun_normal_(layer.weight)
    nn.init.zeros_(layer.bias)


def init_gru_(gru: nn.GRU) -> None:
    """flax GRUCell defaults: input kernels LeCun normal, recurrent kernels orthogonal, zero biases."""
    for name, param in gru.named_parameters():
        if name.startswith("weight_ih"):
            lecun_normal_(param.data)
        elif name.startswith("weight_hh"):
            for block in param.data.chunk(3, dim=0):
                nn.init.orthogonal_(block)
        else:
            nn.init.zeros_(param)
