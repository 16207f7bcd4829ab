"""How each weighted loss term moves each group of parameters in one update (``log_diagnostics``).

For the weighted terms ``w_k L_k`` of one update and the parameter groups of the learner
(``QLearner.gradient_groups``: trunk, heads, mixers), with ``g_k`` the gradient of ``w_k L_k``
and ``g = sum_k g_k`` the gradient the update clips and steps on:

  ``diag_grad_<term>_<group>``   ||g_k|| on the group (before the shared clip),
  ``diag_share_<term>_<group>``  <g_k, g> / ||g||^2 on the group: the part of the group's step
                                 along g that term k makes (the shares of one group sum to 1; a
                                 negative share pushes against the others),
  ``diag_adam_share_<term>_<group>``  the same share after Adam's per-parameter scaling
                                 1 / (sqrt(v_hat) + eps) (the second moments before this update),
                                 which sets the size of what the parameters really move,
  ``diag_grad_total``, ``diag_clip_scale``  ||g|| over all groups and min(1, clip / ||g||), the
                                 factor the shared clip applies to every term alike.

and, from ``mixer_slope``, ``diag_mixer_slope`` (and ``diag_option_mixer_slope`` for Psi): the mean
|d mixed / d mixed-in| per agent, how much of a mixed TD error's gradient reaches the agents
(1 for VDN; a hypernetwork mixer starts near ``mixer_init_scale`` squared).

Costs one extra backward pass per term, so the learner computes it only at its log steps.
"""
from __future__ import annotations

import torch

from learners.utils import Term


def _dot(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    return float(sum((x * y).sum() for x, y in zip(a, b)))


def adam_scales(optimiser: torch.optim.Optimizer, params: list[torch.nn.Parameter]) -> list[torch.Tensor] | None:
    """``1 / (sqrt(v_hat) + eps)`` per parameter from an Adam/AdamW state, or None before its first step
    (or for another optimiser)."""
    if not isinstance(optimiser, torch.optim.Adam | torch.optim.AdamW):
        return None
    group = optimiser.param_groups[0]
    beta2, eps = group["betas"][1], group["eps"]
    scales = []
    for p in params:
        state = optimiser.state.get(p)
        if not state or "exp_avg_sq" not in state:
            return None
        correction = 1 - beta2 ** float(state["step"])
        scales.append(1.0 / ((state["exp_avg_sq"] / correction).sqrt() + eps))
    return scales


def term_gradient_stats(weighted: dict[str, Term], groups: dict[str, list[torch.nn.Parameter]], clip: float,
                        optimiser: torch.optim.Optimizer) -> dict[str, float]:
    """The stats of the module docstring for the learner's ``optimiser`` (the Adam shares need its
    second moments); keeps the terms' graphs (the update's backward follows)."""
    params = [p for members in groups.values() for p in members]
    grads = {}
    for name, (weight, value) in weighted.items():
        if weight == 0 or not value.requires_grad:
            grads[name] = [torch.zeros_like(p) for p in params]
            continue
        found = torch.autograd.grad(weight * value, params, retain_graph=True, allow_unused=True)
        grads[name] = [torch.zeros_like(p) if g is None else g for p, g in zip(params, found)]
    total = [sum(gs[i] for gs in grads.values()) for i in range(len(params))]
    total_norm = _dot(total, total) ** 0.5
    stats = {"diag_grad_total": total_norm, "diag_clip_scale": min(1.0, clip / total_norm) if total_norm > 0 else 1.0}
    scales = adam_scales(optimiser, params)
    start = 0
    for group, members in groups.items():
        part = slice(start, start + len(members))
        start += len(members)
        g = total[part]
        g_sq = _dot(g, g)
        scaled_g = [x * s for x, s in zip(g, scales[part])] if scales is not None else None
        scaled_sq = _dot(scaled_g, scaled_g) if scaled_g is not None else 0.0
        for name, gs in grads.items():
            mine = gs[part]
            stats[f"diag_grad_{name}_{group}"] = _dot(mine, mine) ** 0.5
            stats[f"diag_share_{name}_{group}"] = _dot(mine, g) / g_sq if g_sq > 0 else 0.0
            if scaled_g is not None:
                scaled_mine = [x * s for x, s in zip(mine, scales[part])]
                stats[f"diag_adam_share_{name}_{group}"] = _dot(scaled_mine, scaled_g) / scaled_sq if scaled_sq > 0 else 0.0
    return stats


def mixer_slope(mixed: torch.Tensor, inputs: torch.Tensor, mask: torch.Tensor) -> float:
    """Mean of ``|d mixed_t / d inputs_t^i|`` over the agents of the transitions in ``mask``:
    ``mixed [B, T]`` is a mixer's output over ``inputs [B, T, N]`` (a transition's output depends on
    its own inputs only); keeps the graph."""
    (slope,) = torch.autograd.grad(mixed.sum(), inputs, retain_graph=True)
    weights = mask[..., None].expand_as(slope)
    return float((slope.abs() * weights).sum() / weights.sum().clamp(min=1))
