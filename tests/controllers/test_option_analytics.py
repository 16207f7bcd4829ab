import csv
import json
import math

import pytest
import torch

from components.episode_buffer import EpisodeBatch
from components.scheme import build_scheme
from controllers.option_analytics import action_names, batch_option_stats, option_stats, write_action_names, write_trace
from controllers.option_controller import OptionMAC

# 1 episode of 5 filled steps (+1 padding), 2 agents, 3 options, 2 actions
OPTIONS = torch.tensor([[[0, 1], [0, 1], [2, 1], [0, 0], [0, 0], [1, 2]]])
ACTIONS = torch.tensor([[[0, 1], [1, 1], [0, 1], [0, 0], [0, 1], [1, 1]]])
MASK = torch.tensor([[1, 1, 1, 1, 1, 0]])


def test_durations_switches_and_one_step_share():
    stats = option_stats(OPTIONS, ACTIONS, MASK, n_options=3, n_actions=2)
    # agent 0 runs: [0, 0], [2], [0, 0]; agent 1: [1, 1, 1], [0, 0]; the padding step is ignored
    assert stats["option_duration_mean"] == pytest.approx(10 / 5)
    assert stats["option_one_step_share"] == pytest.approx(1 / 5)
    assert stats["option_switch_rate"] == pytest.approx(3 / 8)


def test_usage_and_action_entropy_per_agent_and_option():
    stats = option_stats(OPTIONS, ACTIONS, MASK, n_options=3, n_actions=2)
    assert stats["option_usage_agent0_option0"] == pytest.approx(4 / 5)
    assert stats["option_usage_agent0_option2"] == pytest.approx(1 / 5)
    assert stats["option_usage_agent0_option1"] == 0.0
    assert stats["option_usage_agent1_option1"] == pytest.approx(3 / 5)
    # agent 0 under option 0 took actions 0, 1, 0, 0: entropy of (3/4, 1/4)
    h = -(0.75 * math.log(0.75) + 0.25 * math.log(0.25))
    assert stats["option_entropy_agent0_option0"] == pytest.approx(h)
    assert stats["option_entropy_agent0_option2"] == 0.0
    assert "option_entropy_agent0_option1" not in stats  # never used
    # agent 1: option 1 always action 1 (0), option 0 actions 0, 1 (log 2)
    assert stats["option_entropy_agent1_option0"] == pytest.approx(math.log(2))
    assert stats["option_entropy_mean"] == pytest.approx((h + 0 + 0 + math.log(2)) / 4)


def test_action_divergence_between_options():
    # agent 0: option 0 took actions (0, 1, 0, 0), option 2 took (0): JSD of (3/4, 1/4) and (1, 0);
    # agent 1: option 1 always action 1, option 0 actions (0, 1): JSD of (0, 1) and (1/2, 1/2)
    stats = option_stats(OPTIONS, ACTIONS, MASK, n_options=3, n_actions=2)

    def jsd(p, q):
        m = [(a + b) / 2 for a, b in zip(p, q)]
        kl = [sum(x * math.log2(x / y) for x, y in zip(d, m) if x > 0) for d in (p, q)]
        return sum(kl) / 2

    assert stats["option_action_jsd_agent0"] == pytest.approx(jsd([0.75, 0.25], [1.0, 0.0]))
    assert stats["option_action_jsd_agent1"] == pytest.approx(jsd([0.0, 1.0], [0.5, 0.5]))
    assert stats["option_action_jsd_mean"] == pytest.approx((jsd([0.75, 0.25], [1.0, 0.0]) + jsd([0.0, 1.0], [0.5, 0.5])) / 2)
    # disjoint actions: 1 bit; one option only: no pair, no statistic
    disjoint = option_stats(torch.tensor([[[0], [1]]]), torch.tensor([[[0], [1]]]), torch.tensor([[1, 1]]), 2, 2)
    assert disjoint["option_action_jsd_agent0"] == pytest.approx(1.0)
    single = option_stats(torch.tensor([[[0], [0]]]), torch.tensor([[[0], [1]]]), torch.tensor([[1, 1]]), 2, 2)
    assert "option_action_jsd_agent0" not in single and "option_action_jsd_mean" not in single


def test_episodes_are_separate_runs():
    options = torch.tensor([[[1], [1], [0]], [[1], [1], [1]]])
    mask = torch.tensor([[1, 1, 0], [1, 1, 1]])
    stats = option_stats(options, torch.zeros_like(options), mask, n_options=2, n_actions=1)
    assert stats["option_duration_mean"] == pytest.approx(5 / 2)
    assert stats["option_switch_rate"] == 0.0


def make_batch():
    info = {"n_agents": 2, "n_actions": 2, "obs_shape": 1, "state_shape": 1, "episode_limit": 5}
    scheme, groups, preprocess = build_scheme(info, OptionMAC.extra_scheme)
    batch = EpisodeBatch(scheme, groups, 2, 6, preprocess=preprocess)
    batch.update({"prev_options": OPTIONS.expand(2, -1, -1), "actions": ACTIONS.expand(2, -1, -1),
                  "filled": MASK.expand(2, -1), "reward": torch.arange(6.0).expand(2, -1)})
    return batch


def test_batch_stats_read_the_executing_option_field():
    stats = batch_option_stats(make_batch(), "prev_options", n_options=3, n_actions=2)
    assert stats["option_duration_mean"] == pytest.approx(2.0)
    assert "option_duration_mean_incl_initial" not in stats


def test_batch_stats_skip_the_random_initial_option():
    """From step 1 on (DIOMIX's first step runs the random o_{-1}): agent 0 runs [0], [2], [0, 0],
    agent 1 [1, 1], [0, 0]; the statistics over every step keep the suffix ``_incl_initial``."""
    stats = batch_option_stats(make_batch(), "prev_options", n_options=3, n_actions=2,
                               first_policy_step=OptionMAC.first_policy_step)
    assert stats["option_duration_mean"] == pytest.approx(8 / 5)
    assert stats["option_one_step_share"] == pytest.approx(2 / 5)
    assert stats["option_switch_rate"] == pytest.approx(3 / 6)
    assert stats["option_usage_agent0_option0"] == pytest.approx(3 / 4)
    assert stats["option_duration_mean_incl_initial"] == pytest.approx(10 / 5)
    assert stats["option_switch_rate_incl_initial"] == pytest.approx(3 / 8)


def test_trace_rows_and_action_names(tmp_path):
    rows = write_trace(tmp_path / "t" / "150.csv", make_batch(), "prev_options", n_episodes=1)
    assert rows == 10
    with open(tmp_path / "t" / "150.csv") as f:
        table = list(csv.DictReader(f))
    assert table[0] == {"episode": "0", "t": "0", "agent": "0", "option": "0", "action": "0", "reward": "0"}
    assert table[5] == {"episode": "0", "t": "2", "agent": "1", "option": "1", "action": "1", "reward": "2"}
    assert action_names({"n_actions": 2, "action_names": ["stop", "attack-0"]}) == ["stop", "attack-0"]
    assert action_names({"n_actions": 2}) == ["a0", "a1"]
    path = write_action_names(tmp_path / "t", ["x", "y"])
    assert json.loads(path.read_text()) == ["x", "y"]
