"""VDN: the team value is the sum of the agents' values."""
from __future__ import annotations

import torch
import torch.nn as nn


class VDNMixer(nn.Module):
    """``forward(agent_qs [B, T, N], states [B, T, S]) -> q_tot [B, T, 1]`` = sum over agents."""

    def __init__(self, n_agents: int, state_dim: int, args=None):
        super().__init__()

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        return agent_qs.sum(dim=-1, keepdim=True)
