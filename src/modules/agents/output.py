"""AgentOutput: what every agent's forward pass returns, and what every controller passes on."""
from __future__ import annotations

from typing import NamedTuple

import torch


class AgentOutput(NamedTuple):
    """One forward pass over ``BN = batch * agents`` sequences of length T.

    Every agent's ``forward(inputs [BN, T, in], hidden [1, BN, H], starts [BN, T] | None,
    test_mode, generator)`` returns one; ``generator`` (None: torch's global RNG) feeds the
    agent's random draws, if it makes any (LDSA's Gumbel noise).

    An agent returns its fields as ``[BN, T, ...]``; a controller lays them out per batch,
    ``[B, T, N, ...]`` (``[B, N, ...]`` for a single rollout step). Fields an agent does not
    compute are None.

    q:          action values, ``[..., A]``; for option agents one row per option, ``[..., O, A]``
    hidden:     the recurrent state after the last step, ``[1, BN, H]`` (never re-laid out)
    option_q:   option values Q_Omega, ``[..., O]`` (DIOMIX agents)
    logits:     subtask selection logits, ``[..., K]`` (LDSA)
    selection:  one-hot subtask choice, ``[..., K]`` (LDSA; straight-through in training)
    """

    q: torch.Tensor
    hidden: torch.Tensor
    option_q: torch.Tensor | None = None
    logits: torch.Tensor | None = None
    selection: torch.Tensor | None = None
