"""Option analytics from an EpisodeBatch: durations, switches, usage, per-option action entropy,
and CSV traces for src/tools/plot_options.py.

Generic over controllers: it reads the option that *executes* the action at each step from a
batch field ``[B, T, N, 1]`` (DIOMIX: ``prev_options``, the option chosen at t-1; a controller whose
option at t governs the action at t, e.g. LDSA's subtasks, stores it in ``options``). Only filled
steps count, and only those whose option the policy chose (``batch_option_stats``).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import torch

from components.episode_buffer import EpisodeBatch

TRACE_COLUMNS = ("episode", "t", "agent", "option", "action", "reward")


def option_stats(options: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor, n_options: int,
                 n_actions: int) -> dict[str, float]:
    """Statistics of option execution.

    ``options, actions [B, T, N]`` long (the executing option and the action at each step),
    ``mask [B, T]`` 1 at filled steps (a prefix of each episode). A run is a maximal stretch of
    one agent executing the same option; a run cut by the episode end counts with its length.
      option_duration_mean: mean run length (steps),
      option_one_step_share: share of runs of length 1,
      option_switch_rate: share of consecutive step pairs where the option changes,
      option_usage_agent{i}_option{k}: share of agent i's steps under option k,
      option_entropy_agent{i}_option{k}: entropy (nats) of the actions agent i takes under
        option k (only for options it used); option_entropy_mean: their mean,
      option_action_jsd_agent{i}: mean over pairs of options agent i used of the Jensen-Shannon
        divergence (bits, in [0, 1]) between their action distributions: 0 when the options act
        alike, 1 when they never take the same action; option_action_jsd_mean: the mean over
        agents that used two options or more.
    """
    valid = mask.bool()[..., None].expand_as(options)
    pair = valid[:, 1:] & valid[:, :-1]
    changed = options[:, 1:] != options[:, :-1]
    starts = valid.clone()
    starts[:, 1:] &= changed | ~valid[:, :-1]
    ends = valid.clone()
    ends[:, :-1] &= changed | ~valid[:, 1:]
    n_runs = starts.sum().clamp(min=1).float()
    stats = {
        "option_duration_mean": (valid.sum() / n_runs).item(),
        "option_one_step_share": ((starts & ends).sum() / n_runs).item(),
        "option_switch_rate": ((pair & changed).sum() / pair.sum().clamp(min=1)).item(),
    }
    n_agents = options.shape[-1]
    flat_valid = valid.reshape(-1, n_agents)
    flat_options = options.reshape(-1, n_agents)
    flat_actions = actions.reshape(-1, n_agents)
    entropies, divergences = [], []
    for i in range(n_agents):
        own = flat_valid[:, i]
        counts = torch.zeros(n_options, n_actions)
        counts.index_put_((flat_options[own, i].cpu(), flat_actions[own, i].cpu()), torch.ones(int(own.sum())),
                          accumulate=True)
        per_option = counts.sum(1)
        for k in range(n_options):
            stats[f"option_usage_agent{i}_option{k}"] = (per_option[k] / per_option.sum().clamp(min=1)).item()
            if per_option[k] > 0:
                p = counts[k] / per_option[k]
                used = p[p > 0]
                entropy = float((used * (1 / used).log()).sum())
                stats[f"option_entropy_agent{i}_option{k}"] = entropy
                entropies.append(entropy)
        used_options = [counts[k] / per_option[k] for k in range(n_options) if per_option[k] > 0]
        pairs = [jensen_shannon_bits(p, q) for a, p in enumerate(used_options) for q in used_options[a + 1:]]
        if pairs:
            stats[f"option_action_jsd_agent{i}"] = sum(pairs) / len(pairs)
            divergences.append(stats[f"option_action_jsd_agent{i}"])
    if entropies:
        stats["option_entropy_mean"] = sum(entropies) / len(entropies)
    if divergences:
        stats["option_action_jsd_mean"] = sum(divergences) / len(divergences)
    return stats


def jensen_shannon_bits(p: torch.Tensor, q: torch.Tensor) -> float:
    """JSD(p, q) = (KL(p || m) + KL(q || m)) / 2 with m = (p + q) / 2, in bits, for two
    distributions over the same actions ``[A]``."""
    m = (p + q) / 2

    def kl(a: torch.Tensor) -> float:
        used = a > 0
        return float((a[used] * (a[used] / m[used]).log2()).sum())

    return (kl(p) + kl(q)) / 2


def batch_option_stats(batch: EpisodeBatch, field: str, n_options: int, n_actions: int,
                       first_policy_step: int = 0) -> dict[str, float]:
    """``option_stats`` of an EpisodeBatch whose ``field`` holds the executing option, over the
    steps from ``first_policy_step`` on: the steps whose executing option the policy chose.

    DIOMIX's first step runs the uniformly random o_{-1} (Algorithm 1, line 2), which lasts one
    step whenever the first greedy choice differs from it, so counting it would make up most of
    the one-step share; its controller declares ``first_policy_step = 1``. Where that skips
    steps, the statistics over every step are also returned with the suffix ``_incl_initial``.
    """
    options, actions, filled = batch[field][..., 0], batch["actions"][..., 0], batch["filled"][..., 0]
    chosen = filled.clone()
    chosen[:, :first_policy_step] = 0
    stats = option_stats(options, actions, chosen, n_options, n_actions)
    if first_policy_step > 0:
        every = option_stats(options, actions, filled, n_options, n_actions)
        for key in ("option_duration_mean", "option_one_step_share", "option_switch_rate"):
            stats[f"{key}_incl_initial"] = every[key]
    return stats


def write_trace(path: Path, batch: EpisodeBatch, field: str, n_episodes: int) -> int:
    """Write the first ``n_episodes`` episodes of ``batch`` as CSV rows (``TRACE_COLUMNS``), one
    per filled step and agent; returns the number of rows."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    options = batch[field][:n_episodes, :, :, 0].tolist()
    actions = batch["actions"][:n_episodes, :, :, 0].tolist()
    rewards = batch["reward"][:n_episodes, :, 0].tolist()
    filled = batch["filled"][:n_episodes, :, 0].tolist()
    rows = 0
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(TRACE_COLUMNS)
        for e, steps in enumerate(filled):
            for t, is_filled in enumerate(steps):
                if not is_filled:
                    continue
                for i, (option, action) in enumerate(zip(options[e][t], actions[e][t])):
                    writer.writerow((e, t, i, option, action, f"{rewards[e][t]:.6g}"))
                    rows += 1
    return rows


def action_names(env_info: dict[str, Any]) -> list[str]:
    """The env's readable action names, or ``a<k>`` where it gives none."""
    names = env_info.get("action_names")
    if names and len(names) == env_info["n_actions"]:
        return [str(name) for name in names]
    return [f"a{k}" for k in range(env_info["n_actions"])]


def write_action_names(directory: Path, names: list[str]) -> Path:
    """``action_names.json`` beside the traces, read by the plot script."""
    path = Path(directory) / "action_names.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(names))
    return path
