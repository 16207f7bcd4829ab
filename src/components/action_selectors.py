"""Action selection over availability masks."""
from __future__ import annotations

import numpy as np
import torch

from components.epsilon_schedules import DecayThenFlatSchedule


class EpsilonGreedyActionSelector:
    """Epsilon-greedy over available actions; epsilon follows a linear schedule in env steps.

    ``select(values [B, N, A], avail [B, N, A] or None, t_env, test_mode) -> actions [B, N] long``
    (on the CPU; ``avail`` None: every choice is available, as for options). Random choices are uniform over each agent's available actions; test mode is
    greedy. The choice runs in numpy: at rollout sizes a torch op's dispatch on a CPU costs several
    times a numpy op's (docs/performance.md), and the runner hands the actions to a numpy env anyway. Random draws
    come from numpy's global RNG (seeded by the run and saved in its checkpoints) unless ``rng``
    is given.
    """

    def __init__(self, start: float, finish: float, anneal_time: int, rng: np.random.RandomState | None = None):
        self.schedule = DecayThenFlatSchedule(start, finish, anneal_time)
        self.epsilon = self.schedule.eval(0)
        self.rng = rng

    def select(self, values: torch.Tensor, avail: torch.Tensor | None, t_env: int, test_mode: bool = False) -> torch.Tensor:
        q = values.detach().cpu().numpy()
        unavailable = np.zeros(q.shape, dtype=bool) if avail is None else avail.cpu().numpy() == 0
        greedy = np.where(unavailable, -np.inf, q).argmax(axis=-1)
        if test_mode:
            return torch.from_numpy(greedy)
        self.epsilon = self.schedule.eval(t_env)
        rng = self.rng or np.random
        explore = rng.random_sample(greedy.shape) < self.epsilon
        # the argmax of uniform noise over the available actions is a uniform available action
        noise = rng.random_sample(unavailable.shape)
        noise[unavailable] = -1.0
        return torch.from_numpy(np.where(explore, noise.argmax(axis=-1), greedy))


REGISTRY = {"epsilon_greedy": EpsilonGreedyActionSelector}
