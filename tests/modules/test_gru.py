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


def test_episode_starts_inside_a_row_restart_from_a_zero_hidden_state():
    """A row holding two sequences back to back, with ``starts`` at the second, gives the outputs
    of the two sequences run separately from zero; without starts it is the fused call."""
    torch.manual_seed(1)
    rnn = nn.GRU(3, 4, batch_first=True)
    first, second = torch.randn(2, 3, 3), torch.randn(2, 2, 3)
    zero = torch.zeros(1, 2, 4)
    starts = torch.zeros(2, 5)
    starts[:, 0] = starts[:, 3] = 1
    out, last = run_gru(rnn, torch.cat([first, second], dim=1), torch.randn(1, 2, 4), starts)
    expected_first, _ = rnn(first, zero)
    expected_second, expected_last = rnn(second, zero)
    assert torch.allclose(out, torch.cat([expected_first, expected_second], dim=1), atol=1e-6)
    assert torch.allclose(last, expected_last, atol=1e-6)
    carried, _ = rnn(torch.cat([first, second], dim=1), zero)
    assert not torch.allclose(carried[:, 3:], expected_second, atol=1e-3)
    only_first = torch.zeros(2, 5)
    only_first[:, 0] = 1
    assert torch.equal(run_gru(rnn, torch.cat([first, second], dim=1), zero, only_first)[0], carried)


def test_a_row_with_resets_matches_gru_cell_steps_in_values_and_gradients():
    """The reset path (input projections batched over time) against a plain loop of
    ``torch.gru_cell`` steps from the same weights: outputs, the input's and the weights' gradients."""
    torch.manual_seed(2)
    rnn = nn.GRU(5, 6, batch_first=True)
    x = torch.randn(3, 7, 5, requires_grad=True)
    hidden = torch.randn(1, 3, 6)
    starts = torch.zeros(3, 7)
    starts[0, 2] = starts[1, 5] = starts[2, 0] = starts[2, 4] = 1
    out, last = run_gru(rnn, x, hidden, starts)
    (out * torch.arange(1.0, 8.0)[None, :, None]).sum().backward()
    grads = [x.grad.clone(), *(p.grad.clone() for p in rnn.parameters())]

    x.grad = None
    rnn.zero_grad()
    h, steps = hidden[0], []
    for t in range(7):
        h = torch.gru_cell(x[:, t], h * (1 - starts[:, t, None]), rnn.weight_ih_l0, rnn.weight_hh_l0,
                           rnn.bias_ih_l0, rnn.bias_hh_l0)
        steps.append(h)
    expected = torch.stack(steps, dim=1)
    (expected * torch.arange(1.0, 8.0)[None, :, None]).sum().backward()
    assert torch.allclose(out, expected, atol=1e-6) and torch.allclose(last[0], expected[:, -1], atol=1e-6)
    for got, want in zip(grads, [x.grad, *(p.grad for p in rnn.parameters())]):
        assert torch.allclose(got, want, atol=1e-5)
