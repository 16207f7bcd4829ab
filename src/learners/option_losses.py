"""DIOMIX's option terms (docs/diomix.md): the individual option advantage of Definition 1, the
option loss L_Omega of eq. 3 and the KL regulariser L_lambda of eqs. 4-5. (L_TD, eq. 6, is
QLearner's TD term: ``learners.utils.squared_td_loss``.)

Shapes: B rows, T transitions (the batch's time axis minus its final slot), N agents, O options.
"""
from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn as nn
import torch.nn.functional as F

from learners.utils import masked_mean, squared_td_loss
from modules.mixers.input import MixerInput


def individual_option_advantage(q_options: torch.Tensor) -> torch.Tensor:
    """Definition 1: ``A^i(h, o) = Q_Omega^i(h, o) - max_o' Q_Omega^i(h, o')``; ``[..., O] -> [..., O]``,
    <= 0 everywhere and 0 at the greedy option."""
    return q_options - q_options.max(dim=-1, keepdim=True).values


def mix_at_options(mixer: nn.Module, option_values: torch.Tensor, options: torch.Tensor,
                   states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Each agent's value at its option, mixed: ``option_values [B, T, N, O]`` at ``options
    [B, T, N, 1]`` (long) -> ``(chosen [B, T, N], mixer(chosen; states [B, T, S]) [B, T])``; the
    mixer also reads the options' one-hots and each agent's greedy value ``max_o option_values``."""
    chosen = torch.gather(option_values, 3, options).squeeze(3)
    mixed = mixer(MixerInput(chosen, states, F.one_hot(options[..., 0], option_values.shape[-1]),
                             option_values.max(dim=-1).values)).squeeze(-1)
    return chosen, mixed


class OptionLoss(NamedTuple):
    """L_Omega and the pieces of it the learner logs and differentiates."""

    loss: torch.Tensor  # L_Omega, a scalar
    td_error: torch.Tensor  # [B, T]: A_tot - y
    a_tot: torch.Tensor  # [B, T]: Psi's output
    chosen: torch.Tensor  # [B, T, N]: A^i(h_t, omega^i_t), Psi's input


def option_loss_eq3(option_values: torch.Tensor, executing: torch.Tensor, states: torch.Tensor,
                    targets: torch.Tensor, mask: torch.Tensor, option_mixer: nn.Module) -> OptionLoss:
    """L_Omega (eq. 3): the masked mean over transitions of ``(A_tot(tau_t, omega_t) - y_t)^2`` with

        A_tot(tau_t, omega_t) = Psi(A^i(h_t, omega^i_t); s_t),
        y_t = r_t + gamma (1 - d_t) PsiBar(ABar^i(hBar_{t+1}, omega^i_{t+1}); s_{t+1})  (given, detached here).

    ``option_values: [B, T, N, O]``, the agents' A^i(h_t, .) (Definition 1; Q_Omega^i itself for the
    figure-7 ablation), ``executing: [B, T, N, 1]`` long, omega_t (the option that ran step t),
    ``states: [B, T, state_shape]``, ``targets: [B, T]``, ``mask: [B, T]`` 1 at the transitions,
    ``option_mixer``: Psi.
    """
    chosen, a_tot = mix_at_options(option_mixer, option_values, executing, states)
    loss, td_error = squared_td_loss(a_tot, targets, mask)
    return OptionLoss(loss, td_error, a_tot, chosen)


def option_kl_loss_eq5(q_options: torch.Tensor, pair_mask: torch.Tensor, kappa: float) -> torch.Tensor:
    """L_lambda (eqs. 4-5): mean over valid consecutive steps of ``sum_i KL(p^i_t || p^i_{t+1})``.

    ``q_options [B, T+1, N, O]``; ``p^i_t = softmax(Q_Omega^i(h_t) / kappa)``;
    ``pair_mask [B, T]`` is 1 where steps t and t+1 are both transitions of the same episode.
    """
    log_p = F.log_softmax(q_options / kappa, dim=-1)
    now, nxt = log_p[:, :-1], log_p[:, 1:]
    kl = (now.exp() * (now - nxt)).sum(dim=-1).sum(dim=-1)
    return masked_mean(kl, pair_mask)
