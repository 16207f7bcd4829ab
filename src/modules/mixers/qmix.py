"""QMIX: a monotone mixing network whose weights are hypernetworks of the state."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from modules.init import orthogonal_linear_
from modules.mixers.input import MixerInput


class QMixer(nn.Module):
    """``forward(MixerInput) -> q_tot [B, T, 1]`` from ``qs [B, T, N]`` and ``states [B, T, S]``.

    q_tot = ELU(q . |W1(s)| + b1(s)) . |W2(s)| + b2(s), with W1, W2 two-layer hypernetworks
    (hidden ``hypernet_embed``), b1 one layer, b2 two layers (hidden ``mixing_embed_dim``), as
    JaxMARL's baseline; every hypernetwork kernel orthogonal with gain ``mixer_init_scale``.
    dq_tot / dq_i >= 0 for every agent (abs weights), so argmax decentralises.
    """

    def __init__(self, n_agents: int, state_dim: int, args):
        super().__init__()
        self.n_agents = n_agents
        embed, hyper = args.mixing_embed_dim, args.hypernet_embed
        self.embed_dim = embed
        self.hyper_w1 = nn.Sequential(nn.Linear(state_dim, hyper), nn.ReLU(), nn.Linear(hyper, embed * n_agents))
        self.hyper_b1 = nn.Linear(state_dim, embed)
        self.hyper_w2 = nn.Sequential(nn.Linear(state_dim, hyper), nn.ReLU(), nn.Linear(hyper, embed))
        self.hyper_b2 = nn.Sequential(nn.Linear(state_dim, embed), nn.ReLU(), nn.Linear(embed, 1))
        for module in self.modules():
            if isinstance(module, nn.Linear):
                orthogonal_linear_(module, args.mixer_init_scale)

    def forward(self, inputs: MixerInput) -> torch.Tensor:
        lead = inputs.qs.shape[:-1]
        qs = inputs.qs.reshape(-1, 1, self.n_agents)
        s = inputs.states.reshape(qs.shape[0], -1)
        w1 = self.hyper_w1(s).abs().view(-1, self.n_agents, self.embed_dim)
        b1 = self.hyper_b1(s).view(-1, 1, self.embed_dim)
        hidden = F.elu(torch.bmm(qs, w1) + b1)
        w2 = self.hyper_w2(s).abs().view(-1, self.embed_dim, 1)
        b2 = self.hyper_b2(s).view(-1, 1, 1)
        return (torch.bmm(hidden, w2) + b2).view(*lead, 1)
