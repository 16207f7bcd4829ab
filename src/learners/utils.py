"""Pieces every value-based learner shares: optimiser, masked means, one-step TD targets and
losses, double-Q action choice."""
from __future__ import annotations

import logging
from types import SimpleNamespace
from typing import Iterable

import torch

# A weighted loss term: (weight in the total loss, value)
Term = tuple[float, torch.Tensor]


def build_optimiser(params: Iterable[torch.nn.Parameter], args: SimpleNamespace) -> torch.optim.Optimizer:
    """Adam, AdamW (decoupled weight decay, as optax.adamw) or RMSprop (PyMARL's, smoothing
    ``optim_alpha``) from ``lr``, ``optim_eps``, ``weight_decay``."""
    params = list(params)
    if args.optimizer == "adamw":
        return torch.optim.AdamW(params, lr=args.lr, eps=args.optim_eps, weight_decay=args.weight_decay)
    if args.optimizer == "adam":
        return torch.optim.Adam(params, lr=args.lr, eps=args.optim_eps, weight_decay=args.weight_decay)
    if args.optimizer == "rmsprop":
        return torch.optim.RMSprop(params, lr=args.lr, alpha=args.optim_alpha, eps=args.optim_eps,
                                   weight_decay=args.weight_decay)
    raise ValueError(f"config key 'optimizer': unknown optimizer '{args.optimizer}' (valid: adam, adamw, rmsprop)")


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``values`` over the entries where ``mask`` (same shape, 0/1) is 1."""
    return (values * mask).sum() / mask.sum().clamp(min=1)


def one_step_targets(rewards: torch.Tensor, terminated: torch.Tensor, next_values: torch.Tensor, gamma: float) -> torch.Tensor:
    """``y_t = r_t + gamma (1 - d_t) next_values_t``, all ``[B, T]``."""
    return rewards + gamma * (1 - terminated) * next_values


def squared_td_loss(values: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Masked mean of ``(values_t - y_t)^2`` over ``[B, T]``, targets detached; returns ``(loss, td_error [B, T])``.

    Both TD losses of the paper take this form: eq. 6 on ``Phi``'s Q_tot, eq. 3 on ``Psi``'s A_tot."""
    td_error = values - targets.detach()
    return masked_mean(td_error**2, mask), td_error


class _ScaleGradient(torch.autograd.Function):
    @staticmethod
    def forward(ctx, values: torch.Tensor, factor: float) -> torch.Tensor:
        ctx.factor = factor
        return values.view_as(values)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        return grad * ctx.factor, None


def scale_gradient(values: torch.Tensor, factor: float) -> torch.Tensor:
    """``values`` unchanged, with the gradient that flows back through them multiplied by ``factor``."""
    return _ScaleGradient.apply(values, factor)


def greedy_actions(q: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """``argmax_a q [..., A]`` over available actions -> ``[..., 1]`` (index 0 if none available)."""
    return q.masked_fill(avail == 0, -1e10).argmax(dim=-1, keepdim=True)


class NonFiniteLossError(FloatingPointError):
    """A loss term became NaN or infinite; names the term and the env step."""

    def __init__(self, term: str, t_env: int, note: str = ""):
        super().__init__(f"loss term '{term}' is not finite at t_env {t_env}" + (f"; {note}" if note else ""))
        self.term = term
        self.t_env = t_env


def check_update(terms: dict[str, torch.Tensor], q_abs_max: float, t_env: int, args) -> bool:
    """Guards run before every optimiser step.

    A non-finite loss term raises NonFiniteLossError, or (``skip_nonfinite_updates``) is logged
    and the update skipped (returns False). ``|Q| > q_divergence_bound`` logs a warning.
    """
    console = logging.getLogger("diomix")
    for name, value in terms.items():
        if not bool(torch.isfinite(value).all()):
            if args.skip_nonfinite_updates:
                console.warning(f"skipping the update at t_env {t_env}: loss term '{name}' is not finite")
                return False
            raise NonFiniteLossError(name, t_env)
    if q_abs_max > args.q_divergence_bound:
        console.warning(f"Q-values diverging at t_env {t_env}: max |Q| = {q_abs_max:.4g} > "
                        f"q_divergence_bound {args.q_divergence_bound:.4g}")
    return True
