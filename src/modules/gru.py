"""One entry point for the agents' GRUs: a fused sequence call, or a single cell step."""
from __future__ import annotations

import torch
import torch.nn as nn


def run_gru(rnn: nn.GRU, x: torch.Tensor, hidden: torch.Tensor,
            starts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """``rnn(x [BN, T, H_in], hidden [1, BN, H]) -> (out [BN, T, H], last hidden [1, BN, H])``.

    ``starts [BN, T]`` (0/1), when given, marks the steps where a new episode begins: the hidden
    state entering such a step is zero, as after ``init_hidden`` (rows of the chunk replay unit
    hold several episodes). Without a start past step 0 the sequence runs as one fused nn.GRU
    call; with one, step by step through the same cell.

    For T = 1 (every rollout step) the same equations run as ``torch.gru_cell`` on the GRU's
    own weights: at rollout sizes nn.GRU's sequence machinery costs more than the cell itself
    (docs/performance.md).
    """
    if starts is not None:
        hidden = hidden * (1 - starts[:, 0]).to(hidden.dtype)[None, :, None]
        if bool(starts[:, 1:].any()):
            return _run_with_resets(rnn, x, hidden[0], 1 - starts.to(hidden.dtype))
    if x.shape[1] != 1:
        return rnn(x, hidden)
    h = _cell(rnn, x[:, 0], hidden[0])
    return h.unsqueeze(1), h.unsqueeze(0)


def _cell(rnn: nn.GRU, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    return torch.gru_cell(x, h, rnn.weight_ih_l0, rnn.weight_hh_l0, rnn.bias_ih_l0, rnn.bias_hh_l0)


def _run_with_resets(rnn: nn.GRU, x: torch.Tensor, h: torch.Tensor,
                     keep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Step through ``x [BN, T, H_in]`` from ``h [BN, H]``, zeroing h where ``keep [BN, T]`` is 0."""
    outs = []
    for t in range(x.shape[1]):
        h = _cell(rnn, x[:, t], h * keep[:, t, None])
        outs.append(h)
    return torch.stack(outs, dim=1), h.unsqueeze(0)
