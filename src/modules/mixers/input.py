"""MixerInput: what every mixer is called with."""
from __future__ import annotations

from typing import NamedTuple

import torch


class MixerInput(NamedTuple):
    """The agents' values to mix at each of ``T`` steps of ``B`` rows.

    qs:        ``[B, T, N]`` each agent's value of its chosen action (or option)
    states:    ``[B, T, S]`` the global state
    choices:   ``[B, T, N, C]`` one-hot of the chosen actions (options) that ``qs`` are the values of
    max_qs:    ``[B, T, N]`` each agent's greedy value over its available choices

    VDN and QMIX read ``qs`` and ``states``; ``choices`` and ``max_qs`` are there for mixers
    that need the joint choice and the agents' greedy values (QPLEX-style dueling mixers).
    """

    qs: torch.Tensor
    states: torch.Tensor
    choices: torch.Tensor
    max_qs: torch.Tensor
