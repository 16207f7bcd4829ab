"""The option terms of DIOMIX's loss that are not plain TD regressions (docs/diomix.md): the
individual option advantage of Definition 1 and the KL regulariser of eqs. 4-5. (Eqs. 3 and 6
are one-step TD losses: ``learners.utils.squared_td_loss``.)

Shapes: B rows, T transitions (the batch's time axis minus its final slot), N agents, O options.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from learners.utils import masked_mean


def individual_option_advantage(q_options: torch.Tensor) -> torch.Tensor:
    """Definition 1: ``A^i(h, o) = Q_Omega^i(h, o) - max_o' Q_Omega^i(h, o')``; ``[..., O] -> [..., O]``,
    <= 0 everywhere and 0 at the greedy option."""
    return q_options - q_options.max(dim=-1, keepdim=True).values


def option_kl_loss_eq5(q_options: torch.Tensor, pair_mask: torch.Tensor, kappa: float) -> torch.Tensor:
    """L_lambda (eqs. 4-5): mean over valid consecutive steps of ``sum_i KL(p^i_t || p^i_{t+1})``.

    ``q_options [B, T+1, N, O]``; ``p^i_t = softmax(Q_Omega^i(h_t) / kappa)``;
    ``pair_mask [B, T]`` is 1 where steps t and t+1 are both transitions of the same episode.
    """
    log_p = F.log_softmax(q_options / kappa, dim=-1)
    now, nxt = log_p[:, :-1], log_p[:, 1:]
    kl = (now.exp() * (now - nxt)).sum(dim=-1).sum(dim=-1)
    return masked_mean(kl, pair_mask)
