import torch
import torch.nn as nn

from modules.gru import run_gru


def test_single_step_matches_the_fused_sequence_call():
    torch.manual_seed(0)
    rnn = nn.GRU(5, 7, batch_first=True)
    x = torch.randn(4, 3, 5)
    hidden = torch.randn(1, 4, 7)
    seq_out, seq_last = rnn(x, hidden)
    h = hidden
    for t in range(3):
        out, h = run_gru(rnn, x[:, t : t + 1], h)
        assert out.shape == (4, 1, 7) and h.shape == (1, 4, 7)
        assert torch.allclose(out[:, 0], seq_out[:, t], atol=1e-6)
    assert torch.allclose(h, seq_last, atol=1e-6)


def test_sequences_use_the_gru_itself_and_gradients_flow_through_a_step():
    rnn = nn.GRU(3, 2, batch_first=True)
    x = torch.randn(2, 4, 3)
    hidden = torch.zeros(1, 2, 2)
    out, last = run_gru(rnn, x, hidden)
    expected_out, expected_last = rnn(x, hidden)
    assert torch.equal(out, expected_out) and torch.equal(last, expected_last)
    step_out, _ = run_gru(rnn, x[:, :1], hidden)
    step_out.sum().backward()
    assert rnn.weight_ih_l0.grad is not None and rnn.weight_ih_l0.grad.abs().sum() > 0
