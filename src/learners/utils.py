"""Pieces every value-based learner shares: optimiser, masked means, double-Q action choice."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Iterable

import torch


def build_optimizer(params: Iterable[torch.nn.Parameter], args: SimpleNamespace) -> torch.optim.Optimizer:
    """Adam or AdamW (decoupled weight decay, as optax.adamw) from ``lr``, ``optim_eps``, ``weight_decay``."""
    params = list(params)
    if args.optimizer == "adamw":
        return torch.optim.AdamW(params, lr=args.lr, eps=args.optim_eps, weight_decay=args.weight_decay)
    if args.optimizer == "adam":
        return torch.optim.Adam(params, lr=args.lr, eps=args.optim_eps, weight_decay=args.weight_decay)
    raise ValueError(f"config key 'optimizer': unknown optimizer '{args.optimizer}' (valid: adam, adamw)")


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``values`` over the entries where ``mask`` (same shape, 0/1) is 1."""
    return (values * mask).sum() / mask.sum().clamp(min=1)


def greedy_actions(q: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """``argmax_a q [..., A]`` over available actions -> ``[..., 1]`` (index 0 if none available)."""
    return q.masked_fill(avail == 0, -1e10).argmax(dim=-1, keepdim=True)
