import torch

from modules.agents import REGISTRY
from modules.agents.option_rnn_agent import OptionRNNAgent
from modules.agents.rnn_agent import RNNAgent


def test_head_shapes_and_registry():
    agent = REGISTRY["option_rnn"](6, 5, 8, 1.0, 3)
    q_actions, hidden, q_options = agent(torch.randn(4, 7, 6), agent.init_hidden(4))[:3]
    assert q_actions.shape == (4, 7, 3, 5)
    assert q_options.shape == (4, 7, 3)
    assert hidden.shape == (1, 4, 8)


def test_trunk_is_rnn_agent_and_sequence_equals_steps():
    torch.manual_seed(0)
    agent = OptionRNNAgent(input_shape=6, n_actions=4, hidden_dim=8, n_options=2)
    assert isinstance(agent, RNNAgent)
    inputs = torch.randn(3, 5, 6)
    qa_seq, _, qo_seq = agent(inputs, agent.init_hidden(3))[:3]
    hidden = agent.init_hidden(3)
    for t in range(5):
        qa, hidden, qo = agent(inputs[:, t : t + 1], hidden)[:3]
        assert torch.allclose(qa[:, 0], qa_seq[:, t], atol=1e-6)
        assert torch.allclose(qo[:, 0], qo_seq[:, t], atol=1e-6)


def test_heads_read_h_independently():
    torch.manual_seed(1)
    agent = OptionRNNAgent(input_shape=3, n_actions=2, hidden_dim=4, n_options=2)
    inputs = torch.randn(2, 1, 3)
    h, _ = agent.encode(inputs, agent.init_hidden(2))
    qa, _, qo = agent(inputs, agent.init_hidden(2))[:3]
    assert torch.allclose(qo, agent.fc_option(h))
    assert torch.allclose(qa.flatten(-2), agent.fc2(h))


def test_two_options_give_different_greedy_actions():
    agent = OptionRNNAgent(input_shape=3, n_actions=3, hidden_dim=4, n_options=2)
    with torch.no_grad():
        agent.fc2.weight.zero_()
        agent.fc2.bias.copy_(torch.tensor([5.0, 0.0, 0.0, 0.0, 0.0, 7.0]))  # option 0 -> action 0, option 1 -> action 2
    q_actions = agent(torch.randn(1, 1, 3), agent.init_hidden(1)).q
    assert q_actions[0, 0].argmax(-1).tolist() == [0, 2]


def test_init_orthogonal_gain_and_zero_biases():
    agent = OptionRNNAgent(input_shape=10, n_actions=3, hidden_dim=16, init_scale=2.0, n_options=4)
    for head in (agent.fc2, agent.fc_option):  # [rows <= 16, 16]: orthonormal rows scaled by the gain
        w = head.weight
        assert torch.allclose(w @ w.T, 4.0 * torch.eye(w.shape[0]), atol=1e-5)
    assert all((p == 0).all() for n, p in agent.named_parameters() if "bias" in n)
