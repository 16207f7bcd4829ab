import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch
from controllers import REGISTRY
from controllers.option_controller import OptionMAC
from components.scheme import build_scheme
from tests_support import make_args

INFO = {"n_agents": 2, "n_actions": 3, "obs_shape": 4, "state_shape": 5, "episode_limit": 4}


def make_mac(**overrides):
    settings = dict(mac="option_mac", agent="option_rnn", n_options=2, rnn_hidden_dim=8)
    settings.update(overrides)
    args = make_args(**{k: INFO[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")}, **settings)
    scheme, groups, preprocess = build_scheme(INFO, OptionMAC.extra_scheme)
    mac = REGISTRY[args.mac](scheme, groups, args)
    batch = EpisodeBatch(scheme, groups, 3, INFO["episode_limit"] + 1, preprocess=preprocess)
    rng = np.random.default_rng(0)
    batch.update({"obs": rng.normal(size=(3, 5, 2, 4)), "avail_actions": np.ones((3, 5, 2, 3))})
    return mac, batch


def force_heads(mac, action_bias, option_bias):
    """Zero kernels: option o prefers ``action_bias[o]`` everywhere; Q_Omega = ``option_bias``."""
    with torch.no_grad():
        mac.agent.fc2.weight.zero_()
        mac.agent.fc2.bias.copy_(torch.tensor(action_bias, dtype=torch.float32))
        mac.agent.fc_option.weight.zero_()
        mac.agent.fc_option.bias.copy_(torch.tensor(option_bias, dtype=torch.float32))


def test_forward_shapes_and_fields_written():
    mac, batch = make_mac()
    mac.init_hidden(3)
    out = mac.forward(batch, 0)
    assert out.q.shape == (3, 2, 2, 3) and out.option_q.shape == (3, 2, 2)
    assert out.logits is None and out.hidden.shape == (1, 6, mac.args.rnn_hidden_dim)
    mac.init_hidden(3)
    out = mac.forward(batch)
    q_actions, q_options = out.q, out.option_q
    assert q_actions.shape == (3, 5, 2, 2, 3) and q_options.shape == (3, 5, 2, 2)
    mac.init_hidden(3)
    actions = mac.select_actions(batch, t_ep=0, t_env=0)
    assert actions.shape == (3, 2)
    assert batch["options"].shape == (3, 5, 2, 1) and batch["prev_options"].shape == (3, 5, 2, 1)


def test_action_at_t_runs_under_the_option_chosen_at_t_minus_1():
    mac, batch = make_mac()
    # option 0 -> action 0, option 1 -> action 2; Q_Omega prefers option 1
    force_heads(mac, [1.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.0, 3.0])
    torch.manual_seed(0)
    mac.init_hidden(3)
    actions = [mac.select_actions(batch, t_ep=t, t_env=0, test_mode=True) for t in range(3)]
    first = batch["prev_options"][:, 0, :, 0]
    # t = 0: the action follows the random initial option
    assert torch.equal(actions[0], torch.where(first == 1, 2, 0))
    # o_t is the argmax of Q_Omega in test mode, and it executes at t+1
    assert (batch["options"][:, :3] == 1).all()
    assert torch.equal(batch["prev_options"][:, 1:3], batch["options"][:, :2])
    assert (actions[1] == 2).all() and (actions[2] == 2).all()


def test_initial_option_is_uniform():
    mac, batch = make_mac(n_options=2)
    force_heads(mac, [0.0] * 6, [0.0, 3.0])
    torch.manual_seed(1)
    firsts = []
    for _ in range(50):
        mac.init_hidden(3)
        mac.select_actions(batch, t_ep=0, t_env=0, test_mode=True)
        firsts.append(batch["prev_options"][:, 0, :, 0].clone())
    share = torch.stack(firsts).float().mean().item()
    assert 0.35 < share < 0.65


def test_option_epsilon_follows_action_epsilon_unless_set():
    mac, _ = make_mac(epsilon_start=0.7, epsilon_finish=0.2, epsilon_anneal_time=100)
    assert (mac.option_selector.schedule.start, mac.option_selector.schedule.finish,
            mac.option_selector.schedule.time_length) == (0.7, 0.2, 100)
    mac, _ = make_mac(option_epsilon_start=0.5, option_epsilon_finish=0.0, option_epsilon_anneal_time=10)
    assert mac.option_selector.schedule.eval(5) == pytest.approx(0.25)
    assert mac.action_selector.schedule.eval(0) == 1.0


def test_options_explore_with_their_own_epsilon():
    mac, batch = make_mac(epsilon_start=0.0, epsilon_finish=0.0, option_epsilon_start=1.0, option_epsilon_finish=1.0)
    force_heads(mac, [1.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.0, 3.0])
    torch.manual_seed(2)
    mac.init_hidden(3)
    chosen = []
    for t in range(4):
        actions = mac.select_actions(batch, t_ep=t, t_env=0)
        prev = batch["prev_options"][:, t, :, 0]
        assert torch.equal(actions, torch.where(prev == 1, 2, 0))  # greedy actions under the running option
        chosen.append(batch["options"][:, t, :, 0])
    assert (torch.stack(chosen) == 0).any()  # random options, although Q_Omega prefers option 1
