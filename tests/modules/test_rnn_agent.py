import torch

from modules.agents.rnn_agent import RNNAgent


def test_sequence_equals_step_by_step():
    torch.manual_seed(0)
    agent = RNNAgent(input_shape=6, n_actions=4, hidden_dim=8)
    inputs = torch.randn(5, 7, 6)
    q_seq, h_seq = agent(inputs, agent.init_hidden(5))[:2]
    hidden = agent.init_hidden(5)
    steps = []
    for t in range(7):
        q, hidden = agent(inputs[:, t : t + 1], hidden)[:2]
        steps.append(q)
    assert q_seq.shape == (5, 7, 4)
    assert torch.allclose(q_seq, torch.cat(steps, dim=1), atol=1e-6)
    assert torch.allclose(h_seq, hidden, atol=1e-6)


def test_init_orthogonal_gain_and_zero_biases():
    agent = RNNAgent(input_shape=10, n_actions=4, hidden_dim=8, init_scale=2.0)
    w = agent.fc1.weight  # [8, 10]: orthonormal rows scaled by the gain
    assert torch.allclose(w @ w.T, 4.0 * torch.eye(8), atol=1e-5)
    assert all((p == 0).all() for n, p in agent.named_parameters() if "bias" in n)
    for block in agent.rnn.weight_hh_l0.chunk(3, 0):
        assert torch.allclose(block @ block.T, torch.eye(8), atol=1e-5)
