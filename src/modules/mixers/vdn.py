"""VDN: the team value is the sum of the agents' values."""
from __future__ import annotations

import torch
import torch.nn as nn

from modules.mixers.input import MixerInput


class VDNMixer(nn.Module):
    """``forward(MixerInput) -> q_tot [B, T, 1]`` = the sum of ``qs [B, T, N]`` over agents."""

    def __init__(self, n_agents: int, state_dim: int, args=None):
        super().__init__()

    def forward(self, inputs: MixerInput) -> torch.Tensor:
        return inputs.qs.sum(dim=-1, keepdim=True)
