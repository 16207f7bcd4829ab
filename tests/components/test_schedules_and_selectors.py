import numpy as np
import torch

from components.action_selectors import EpsilonGreedyActionSelector
from components.epsilon_schedules import DecayThenFlatSchedule


def test_decay_then_flat_values():
    schedule = DecayThenFlatSchedule(1.0, 0.05, 100)
    assert schedule.eval(0) == 1.0
    assert abs(schedule.eval(50) - 0.525) < 1e-12
    assert schedule.eval(100) == 0.05 and schedule.eval(10_000) == 0.05


def test_greedy_respects_availability_and_test_mode():
    selector = EpsilonGreedyActionSelector(1.0, 0.0, 10)
    q = torch.tensor([[[1.0, 5.0, 3.0], [9.0, 0.0, 1.0]]])
    avail = torch.tensor([[[1, 0, 1], [0, 1, 1]]], dtype=torch.uint8)
    assert selector.select(q, avail, t_env=0, test_mode=True).tolist() == [[2, 2]]
    assert selector.select(q, avail, t_env=10).tolist() == [[2, 2]]  # epsilon 0 after anneal


def test_random_actions_only_available_and_uniform():
    selector = EpsilonGreedyActionSelector(1.0, 1.0, 1, rng=np.random.RandomState(0))
    q = torch.zeros(2000, 1, 4)
    avail = torch.tensor([1, 0, 1, 1], dtype=torch.uint8).expand(2000, 1, 4)
    actions = selector.select(q, avail, t_env=0).flatten()
    counts = torch.bincount(actions, minlength=4).float() / 2000
    assert counts[1] == 0
    assert torch.allclose(counts[[0, 2, 3]], torch.full((3,), 1 / 3), atol=0.05)


def test_exploration_rate_follows_epsilon_and_rng_is_reproducible():
    q = torch.arange(4.0).expand(4000, 1, 4)
    avail = torch.ones(4000, 1, 4, dtype=torch.uint8)
    first = EpsilonGreedyActionSelector(0.5, 0.5, 1, rng=np.random.RandomState(3)).select(q, avail, t_env=0)
    again = EpsilonGreedyActionSelector(0.5, 0.5, 1, rng=np.random.RandomState(3)).select(q, avail, t_env=0)
    assert torch.equal(first, again) and first.dtype == torch.int64
    # greedy is action 3; a random choice is 3 a quarter of the time: P(not 3) = 0.5 * 3/4
    assert abs((first != 3).float().mean().item() - 0.375) < 0.03


def test_no_mask_means_every_choice_is_available():
    selector = EpsilonGreedyActionSelector(1.0, 1.0, 1, rng=np.random.RandomState(1))
    q = torch.zeros(4000, 1, 4)
    q[..., 2] = 1.0
    assert selector.select(q, None, t_env=0, test_mode=True).unique().tolist() == [2]
    counts = torch.bincount(selector.select(q, None, t_env=0).flatten(), minlength=4).float() / 4000
    assert torch.allclose(counts, torch.full((4,), 0.25), atol=0.03)
