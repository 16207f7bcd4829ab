"""One entry point for the agents' GRUs: a sequence call (nn.GRU or the fused Function), or a single cell step."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from modules.gru_function import gru_sequence

# config key gru_impl: how run_gru runs sequences (T > 1); rollout steps (T = 1) always take the cell
GRU_IMPLS = ("nn", "fused")


def run_gru(rnn: nn.GRU, x: torch.Tensor, hidden: torch.Tensor, starts: torch.Tensor | None = None,
            impl: str = "nn") -> tuple[torch.Tensor, torch.Tensor]:
    """``rnn(x [BN, T, H_in], hidden [1, BN, H]) -> (out [BN, T, H], last hidden [1, BN, H])``.

    ``starts [BN, T]`` (0/1), when given, marks the steps where a new episode begins: the hidden
    state entering such a step is zero, as after ``init_hidden`` (rows of the chunk replay unit
    hold several episodes). Without a start past step 0 the sequence runs as one fused nn.GRU
    call; with one, step by step through the same cell.

    For T = 1 (every rollout step) the same equations run as ``torch.gru_cell`` on the GRU's
    own weights: at rollout sizes nn.GRU's sequence machinery costs more than the cell itself
    (docs/performance.md).

    ``impl`` (one of ``GRU_IMPLS``) picks how a sequence (T > 1) runs: ``nn`` as above, ``fused``
    as one autograd node with a hand-written backward (``modules.gru_function``), resets and all.
    """
    if impl not in GRU_IMPLS:
        raise ValueError(f"gru_impl {impl!r} is not one of {GRU_IMPLS}")
    if impl == "fused" and x.shape[1] > 1:
        out, last = gru_sequence(rnn, x, hidden[0], starts)
        return out, last.unsqueeze(0)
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
    """Step through ``x [BN, T, H_in]`` from ``h [BN, H]``, zeroing h where ``keep [BN, T]`` is 0.

    ``torch.gru_cell``'s equations, with the input projections of all T steps in one matmul (as
    nn.GRU does on the CPU) and the steps taken apart by ``unbind``: indexing ``x[:, t]`` instead
    makes autograd allocate a zero gradient the size of the whole sequence at every step, which
    cost more than the GRU itself (docs/performance.md, "The GRU change").
    """
    gates_x = F.linear(x.transpose(0, 1), rnn.weight_ih_l0, rnn.bias_ih_l0).unbind(0)
    keeps = keep.t().unsqueeze(-1).unbind(0)
    outs = []
    for gx, k in zip(gates_x, keeps):
        h = h * k
        x_r, x_z, x_n = gx.chunk(3, 1)
        h_r, h_z, h_n = F.linear(h, rnn.weight_hh_l0, rnn.bias_hh_l0).chunk(3, 1)
        r = torch.sigmoid(x_r + h_r)
        z = torch.sigmoid(x_z + h_z)
        n = torch.tanh(x_n + r * h_n)
        h = torch.lerp(n, h, z)  # (1 - z) n + z h, saving no (h - n) for the backward
        outs.append(h)
    return torch.stack(outs, dim=1), h.unsqueeze(0)
