"""VDN with a state-value term: the option-value mixer Psi of DIOMIX-VDN."""
from __future__ import annotations

import torch
import torch.nn as nn

from modules.init import orthogonal_linear_
from modules.mixers.input import MixerInput


class VDNStateMixer(nn.Module):
    """``forward(MixerInput) -> [B, T, 1]`` = sum_i qs_i + V(states).

    DIOMIX mixes individual option advantages A^i <= 0 (zero at each agent's greedy option):
    a pure sum of them is <= 0 and cannot fit positive returns, so V(s) (a two-layer MLP of the
    state, hidden ``mixing_embed_dim``, kernels orthogonal with gain ``mixer_init_scale``)
    carries the state value while the sum keeps the advantage-IGM (eq. 2) decentralised.
    """

    def __init__(self, n_agents: int, state_dim: int, args):
        super().__init__()
        self.value = nn.Sequential(nn.Linear(state_dim, args.mixing_embed_dim), nn.ReLU(),
                                   nn.Linear(args.mixing_embed_dim, 1))
        for module in self.value:
            if isinstance(module, nn.Linear):
                orthogonal_linear_(module, args.mixer_init_scale)

    def forward(self, inputs: MixerInput) -> torch.Tensor:
        return inputs.qs.sum(dim=-1, keepdim=True) + self.value(inputs.states)
