"""Action selection over availability masks."""
from __future__ import annotations

import torch

from components.epsilon_schedules import DecayThenFlatSchedule


class EpsilonGreedyActionSelector:
    """Epsilon-greedy over available actions; epsilon follows a linear schedule in env steps.

    ``select(values [B, N, A], avail [B, N, A], t_env, test_mode) -> actions [B, N] long``.
    Random choices are uniform over each agent's available actions; test mode is greedy.
    """

    def __init__(self, start: float, finish: float, anneal_time: int, generator: torch.Generator | None = None):
        self.schedule = DecayThenFlatSchedule(start, finish, anneal_time)
        self.epsilon = self.schedule.eval(0)
        self.generator = generator

    def select(self, values: torch.Tensor, avail: torch.Tensor, t_env: int, test_mode: bool = False) -> torch.Tensor:
        masked = values.masked_fill(avail == 0, -float("inf"))
        greedy = masked.argmax(dim=-1)
        if test_mode:
            return greedy
        self.epsilon = self.schedule.eval(t_env)
        explore = torch.rand(greedy.shape, generator=self.generator, device=values.device) < self.epsilon
        random_actions = torch.multinomial(
            avail.reshape(-1, avail.shape[-1]).float(), 1, generator=self.generator
        ).view(greedy.shape)
        return torch.where(explore, random_actions, greedy)


REGISTRY = {"epsilon_greedy": EpsilonGreedyActionSelector}
