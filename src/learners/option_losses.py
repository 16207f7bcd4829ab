"""The three DIOMIX loss terms, one function per equation of the paper (docs/diomix.md).

Shapes: B episodes, T transitions (the batch's time axis minus its final slot), N agents,
O options. ``mask [B, T]`` is 1 at filled transitions; ``terminated [B, T]`` is 1 at true
terminals only, so time-limit truncations bootstrap.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from learners.utils import masked_mean


def one_step_targets(rewards: torch.Tensor, terminated: torch.Tensor, next_values: torch.Tensor, gamma: float) -> torch.Tensor:
    """``y_t = r_t + gamma (1 - d_t) next_values_t``, all ``[B, T]``."""
    return rewards + gamma * (1 - terminated) * next_values


def td_loss_eq6(q_tot: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """L_TD (eq. 6): masked mean of ``(Q_tot_t - y_t)^2``; returns ``(loss, td_error [B, T])``.

    ``q_tot = Phi(Q^i(h_t, omega^i_t, u^i_t); s_t)`` with omega^i_t the option that executed
    u^i_t, and ``targets`` built from the target networks at t+1 under omega^i_{t+1}, the
    option that executes u^i_{t+1}; both ``[B, T]``.
    """
    td_error = q_tot - targets.detach()
    return masked_mean(td_error**2, mask), td_error


def individual_option_advantage(q_options: torch.Tensor) -> torch.Tensor:
    """Definition 1: ``A^i(h, o) = Q_Omega^i(h, o) - max_o' Q_Omega^i(h, o')``; ``[..., O] -> [..., O]``,
    <= 0 everywhere and 0 at the greedy option."""
    return q_options - q_options.max(dim=-1, keepdim=True).values


def option_advantage_loss_eq3(a_tot: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """L_Omega (eq. 3): masked mean of ``(A_tot_t - y_t)^2``; returns ``(loss, td_error [B, T])``.

    ``a_tot = Psi(A^i(h_t, omega^i_t); s_t)`` with omega^i_t the option that executed u^i_t
    (Algorithm 1's stored tuple), and ``targets = r_t + gamma (1 - d_t)
    PsiBar(ABar^i(hBar_{t+1}, omega^i_{t+1}); s_{t+1})`` with omega^i_{t+1} the option chosen at t,
    which executes u^i_{t+1}; both ``[B, T]``.
    """
    td_error = a_tot - targets.detach()
    return masked_mean(td_error**2, mask), td_error


def option_kl_loss_eq5(q_options: torch.Tensor, pair_mask: torch.Tensor, kappa: float) -> torch.Tensor:
    """L_lambda (eqs. 4-5): mean over valid consecutive steps of ``sum_i KL(p^i_t || p^i_{t+1})``.

    ``q_options [B, T+1, N, O]``; ``p^i_t = softmax(Q_Omega^i(h_t) / kappa)``;
    ``pair_mask [B, T]`` is 1 where steps t and t+1 are both transitions of the same episode.
    """
    log_p = F.log_softmax(q_options / kappa, dim=-1)
    now, nxt = log_p[:, :-1], log_p[:, 1:]
    kl = (now.exp() * (now - nxt)).sum(dim=-1).sum(dim=-1)
    return masked_mean(kl, pair_mask)
