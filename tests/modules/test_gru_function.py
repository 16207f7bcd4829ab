"""GRUSequence (modules/gru_function.py): its hand-written backward, its agreement with today's
path (run_gru with nn.GRU), and the reading of episode resets (zero the state entering a start)."""
import copy

import pytest
import torch
import torch.nn as nn

from components.scheme import build_scheme
from controllers.basic_controller import BasicMAC
from modules.agents.rnn_agent import RNNAgent
from modules.gru import run_gru
from modules.gru_function import GRUSequence, gru_sequence
from tests_support import make_args

INFO = {"n_agents": 2, "n_actions": 3, "obs_shape": 4, "state_shape": 5, "episode_limit": 6}

# rows x steps: row 0 none, row 1 a start at t=0 only, row 2 inside and at the last step,
# row 3 two starts in a row, row 4 at t=0 and inside
STARTS = [(), (0,), (2, 5), (3, 4), (0, 1)]


def starts_of(steps: int, rows: list[tuple[int, ...]] = STARTS) -> torch.Tensor:
    """``[len(rows), steps]`` 0/1 float, 1 at each row's listed steps."""
    starts = torch.zeros(len(rows), steps)
    for i, row in enumerate(rows):
        starts[i, list(row)] = 1
    return starts


def gru_loop(rnn: nn.GRU, x: torch.Tensor, h: torch.Tensor, zero_before: torch.Tensor) -> torch.Tensor:
    """``[R, T, H]``: ``torch.gru_cell`` step by step from ``h [R, H]``, zeroing the state entering
    step t where ``zero_before[:, t]`` is 1: a reference that states a reading of the resets."""
    outs = []
    for t in range(x.shape[1]):
        h = torch.gru_cell(x[:, t], h * (1 - zero_before[:, t, None]), rnn.weight_ih_l0, rnn.weight_hh_l0,
                           rnn.bias_ih_l0, rnn.bias_hh_l0)
        outs.append(h)
    return torch.stack(outs, dim=1)


@pytest.mark.parametrize("resets", ["starts", "bool", None])
def test_the_backward_passes_gradcheck_in_float64(resets):
    torch.manual_seed(0)
    rnn = nn.GRU(3, 4, batch_first=True).double()
    x = torch.randn(5, 6, 3, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(5, 4, dtype=torch.float64, requires_grad=True)
    starts = {"starts": starts_of(6).double(), "bool": starts_of(6).bool(), None: None}[resets]
    assert torch.autograd.gradcheck(GRUSequence.apply, (x, h0, starts, *rnn.parameters()))


@pytest.mark.parametrize("rows", [STARTS, [(0,), (), (0,)], None], ids=["resets", "first-step-only", "none"])
def test_fused_matches_todays_path_in_float32(rows):
    """Outputs, the last state and the gradients of x, h0 and every GRU parameter, against today's
    path run in float64; the upstream gradients reach both outputs. ``first-step-only`` and
    ``none`` take nn.GRU's own kernel on today's path, ``resets`` its step loop."""
    torch.manual_seed(1)
    rnn = nn.GRU(16, 16, batch_first=True)
    rows_n = 5 if rows is None else len(rows)
    starts = None if rows is None else starts_of(12, rows)
    x = torch.randn(rows_n, 12, 16, requires_grad=True)
    h0 = torch.randn(1, rows_n, 16, requires_grad=True)
    d_out, d_last = torch.randn(rows_n, 12, 16), torch.randn(1, rows_n, 16)

    def run(net: nn.GRU, impl: str, dtype: torch.dtype) -> list[torch.Tensor]:
        xs, hs = x.detach().to(dtype).requires_grad_(), h0.detach().to(dtype).requires_grad_()
        out, last = run_gru(net, xs, hs, starts, impl)
        torch.autograd.backward([out, last], [d_out.to(dtype), d_last.to(dtype)])
        return [out, last, xs.grad, hs.grad, *(p.grad for p in net.parameters())]

    fused = run(rnn, "fused", torch.float32)
    reference = run(copy.deepcopy(rnn).double(), "nn", torch.float64)
    names = ["out", "last", "x", "h0", *(name for name, _ in rnn.named_parameters())]
    for name, got, want in zip(names, fused, reference):
        assert got.dtype == torch.float32
        torch.testing.assert_close(got, want.float(), rtol=1e-4, atol=1e-5, msg=lambda m: f"{name}: {m}")


def test_a_reset_zeroes_the_state_entering_its_step_not_the_one_after():
    """The fused outputs are those of the reading "zero the state entering step t", and differ from
    the state zeroed one step late, one step early, or never, on the rows that have resets."""
    torch.manual_seed(2)
    rnn = nn.GRU(4, 5, batch_first=True)
    x, h0 = torch.randn(5, 6, 4), torch.randn(5, 5)
    starts = starts_of(6)
    with torch.no_grad():
        out, last = gru_sequence(rnn, x, h0, starts)
        late = torch.cat([torch.zeros(5, 1), starts[:, :-1]], dim=1)
        early = torch.cat([starts[:, 1:], torch.zeros(5, 1)], dim=1)
        right = gru_loop(rnn, x, h0, starts)
        wrong = {"late": gru_loop(rnn, x, h0, late), "early": gru_loop(rnn, x, h0, early),
                 "ignored": gru_loop(rnn, x, h0, torch.zeros_like(starts))}
    torch.testing.assert_close(out, right, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(last, right[:, -1], rtol=1e-5, atol=1e-6)
    for reading, other in wrong.items():
        for row in range(1, 5):  # row 0 has no start: every reading agrees there
            assert (out[row] - other[row]).abs().max() > 1e-3, f"row {row} reads as '{reading}'"


def test_no_gradient_crosses_a_reset():
    """What a row computes from a start on depends on nothing before the start: exactly zero
    gradient into earlier inputs and h0; a row without resets gets gradient everywhere."""
    torch.manual_seed(3)
    rnn = nn.GRU(4, 5, batch_first=True)
    x, h0 = torch.randn(3, 6, 4, requires_grad=True), torch.randn(3, 5, requires_grad=True)
    out, last = gru_sequence(rnn, x, h0, starts_of(6, [(), (3,), (5,)]))
    since = torch.arange(6) >= torch.tensor([[3], [3], [5]])  # row 0 from step 3, rows 1-2 from their start
    ((out * since[..., None]).sum() + last.sum()).backward()
    assert torch.all(x.grad[0] != 0) and torch.all(h0.grad[0] != 0)
    assert torch.all(x.grad[1, :3] == 0) and torch.all(x.grad[1, 3:] != 0) and torch.all(h0.grad[1] == 0)
    assert torch.all(x.grad[2, :5] == 0) and torch.all(h0.grad[2] == 0)


def test_the_agent_runs_sequences_through_one_node_with_gru_impl_fused():
    """The config key gru_impl reaches run_gru through the controllers: fused sequences are one
    GRUSequence node with today's values; rollout steps (T = 1) stay on the cell; an unknown impl
    is refused naming the key."""
    torch.manual_seed(4)
    agents = {}
    for impl in ("nn", "fused"):
        torch.manual_seed(4)
        mac = BasicMAC(*build_scheme(INFO, {})[:2], make_args(n_agents=2, n_actions=3, obs_shape=4, state_shape=5,
                                                              gru_impl=impl, rnn_hidden_dim=8))
        agents[impl] = mac.agent
    assert agents["fused"].gru_impl == "fused"
    agent = agents["fused"]
    inputs, hidden, starts = torch.randn(5, 6, agent.fc1.in_features), agent.init_hidden(5), starts_of(6)
    h_nn, last_nn = agents["nn"].encode(inputs, hidden, starts)
    h_fused, last_fused = agent.encode(inputs, hidden, starts)
    assert type(h_fused.grad_fn).__name__ == "GRUSequenceBackward"
    assert type(h_nn.grad_fn).__name__ != "GRUSequenceBackward"
    torch.testing.assert_close(h_fused, h_nn, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(last_fused, last_nn, rtol=1e-5, atol=1e-6)
    step, _ = agent.encode(inputs[:, :1], hidden)
    assert type(step.grad_fn).__name__ != "GRUSequenceBackward"
    with pytest.raises(ValueError, match="config key 'gru_impl': unknown value 'cudnn'"):
        RNNAgent(input_shape=7, n_actions=3, hidden_dim=8, gru_impl="cudnn")
