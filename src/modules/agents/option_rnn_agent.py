"""OptionRNNAgent: RNNAgent's trunk with an option head and an option-conditioned action head."""
from __future__ import annotations

import torch
import torch.nn as nn

from modules.agents.output import AgentOutput
from modules.agents.rnn_agent import RNNAgent
from modules.init import orthogonal_linear_


class OptionRNNAgent(RNNAgent):
    """Per-agent option values and option-conditioned action values (paper Figure 1c).

    inputs -> Linear -> ReLU -> GRU -> h; two heads read h independently:
      option head  Q_Omega(h)      -> ``[n_options]``
      action head  Q(h, omega, .)  -> ``[n_actions]`` for every omega: one linear head per
      option (a single ``Linear(H, n_options * n_actions)``), so an option can reorder the
      action values entirely and the learner gathers whichever option it needs.

    ``forward(inputs [B*N, T, input_dim], hidden [1, B*N, H], starts [B*N, T] | None)`` ->
    ``AgentOutput(q [B*N, T, n_options, n_actions], hidden, option_q [B*N, T, n_options])``.

    With ``option_trunk_grad`` (the default: "The GRU output is fed to both MLP layers
    independently without altercations") every loss term trains the trunk; False is the
    stop-gradient ablation, where the option head reads h without its gradient, so L_Omega and
    L_lambda train the option head (and Psi) and only L_TD shapes the trunk. The values are the
    same either way.
    """

    kind = "options"

    def __init__(self, input_shape: int, n_actions: int, hidden_dim: int, init_scale: float = 1.0, n_options: int = 4,
                 option_trunk_grad: bool = True, gru_impl: str = "nn"):
        super().__init__(input_shape, n_actions, hidden_dim, init_scale, gru_impl)
        self.n_options = n_options
        self.option_trunk_grad = option_trunk_grad
        self.n_actions = n_actions
        self.fc2 = nn.Linear(hidden_dim, n_options * n_actions)
        self.fc_option = nn.Linear(hidden_dim, n_options)
        orthogonal_linear_(self.fc2, init_scale)
        orthogonal_linear_(self.fc_option, init_scale)

    def parameter_groups(self) -> dict[str, list[nn.Module]]:
        """RNNAgent's groups and the option head."""
        return {**super().parameter_groups(), "option_head": [self.fc_option]}

    def forward(self, inputs: torch.Tensor, hidden: torch.Tensor, starts: torch.Tensor | None = None,
                test_mode: bool = False, generator: torch.Generator | None = None) -> AgentOutput:
        h, hidden = self.encode(inputs, hidden, starts)
        q_actions = self.fc2(h).view(*h.shape[:-1], self.n_options, self.n_actions)
        option_q = self.fc_option(h if self.option_trunk_grad else h.detach())
        return AgentOutput(q_actions, hidden, option_q=option_q)
