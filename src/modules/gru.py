"""One entry point for the agents' GRUs: a fused sequence call, or a single cell step."""
from __future__ import annotations

import torch
import torch.nn as nn


def run_gru(rnn: nn.GRU, x: torch.Tensor, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``rnn(x [BN, T, H_in], hidden [1, BN, H]) -> (out [BN, T, H], last hidden [1, BN, H])``.

    For T = 1 (every rollout step) the same equations run as ``torch.gru_cell`` on the GRU's
    own weights: nn.GRU's sequence machinery costs ~90 us more per call at rollout sizes.
    """
    if x.shape[1] != 1:
        return rnn(x, hidden)
    h = torch.gru_cell(x[:, 0], hidden[0], rnn.weight_ih_l0, rnn.weight_hh_l0, rnn.bias_ih_l0, rnn.bias_hh_l0)
    return h.unsqueeze(1), h.unsqueeze(0)
