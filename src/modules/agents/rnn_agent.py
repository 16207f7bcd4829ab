"""RNNAgent: Linear -> ReLU -> GRU -> Linear, shared by all agents."""
from __future__ import annotations

import torch
import torch.nn as nn

from modules.agents.output import AgentOutput
from modules.gru import GRU_IMPLS, run_gru
from modules.init import init_gru_, orthogonal_linear_


class RNNAgent(nn.Module):
    """Per-agent Q-network over action values.

    ``forward(inputs [B*N, T, input_dim], hidden [1, B*N, H], starts [B*N, T] | None)
    -> AgentOutput(q [B*N, T, n_actions], hidden)``. A whole padded episode runs through one fused
    ``nn.GRU`` call; rollouts call it with T = 1; ``starts`` marks episode starts inside a row (chunks).
    """

    # what the controllers that drive it must expect (learners/compatibility.py)
    kind = "actions"

    def __init__(self, input_shape: int, n_actions: int, hidden_dim: int, init_scale: float = 1.0,
                 gru_impl: str = "nn"):
        super().__init__()
        if gru_impl not in GRU_IMPLS:
            raise ValueError(f"config key 'gru_impl': unknown value '{gru_impl}' (valid: {', '.join(GRU_IMPLS)})")
        self.hidden_dim = hidden_dim
        self.gru_impl = gru_impl
        self.fc1 = nn.Linear(input_shape, hidden_dim)
        self.rnn = nn.GRU(hidden_dim, hidden_dim, batch_first=True)
        self.fc2 = nn.Linear(hidden_dim, n_actions)
        orthogonal_linear_(self.fc1, init_scale)
        orthogonal_linear_(self.fc2, init_scale)
        init_gru_(self.rnn)

    def init_hidden(self, batch_size: int) -> torch.Tensor:
        return self.fc1.weight.new_zeros(1, batch_size, self.hidden_dim)

    def parameter_groups(self) -> dict[str, list[nn.Module]]:
        """The modules by role, for the learner's gradient diagnostics."""
        return {"trunk": [self.fc1, self.rnn], "action_head": [self.fc2]}

    def encode(self, inputs: torch.Tensor, hidden: torch.Tensor,
               starts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """GRU features ``h [B*N, T, H]`` and the last hidden state ``[1, B*N, H]``."""
        x = torch.relu(self.fc1(inputs))
        return run_gru(self.rnn, x, hidden, starts, self.gru_impl)

    def forward(self, inputs: torch.Tensor, hidden: torch.Tensor, starts: torch.Tensor | None = None,
                test_mode: bool = False, generator: torch.Generator | None = None) -> AgentOutput:
        h, hidden = self.encode(inputs, hidden, starts)
        return AgentOutput(self.fc2(h), hidden)
