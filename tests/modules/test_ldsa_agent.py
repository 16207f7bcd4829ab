import math

import pytest
import torch

from modules.agents.ldsa_agent import LDSAAgent, select_subtasks, straight_through_onehot


def make_agent(seed: int = 0, **overrides) -> LDSAAgent:
    torch.manual_seed(seed)
    settings = dict(input_shape=6, n_actions=3, hidden_dim=8, n_subtasks=4, subtask_dim=5)
    settings.update(overrides)
    return LDSAAgent(**settings)


def test_shapes_and_sequence_equals_step_by_step():
    agent = make_agent()
    inputs = torch.randn(5, 7, 6)
    out = agent(inputs, agent.init_hidden(5), test_mode=True)
    assert out.q.shape == (5, 7, 3) and out.logits.shape == (5, 7, 4) and out.selection.shape == (5, 7, 4)
    assert out.hidden.shape == (1, 5, 16) and agent.subtask_representations().shape == (4, 5)
    hidden, steps = agent.init_hidden(5), []
    for t in range(7):
        step = agent(inputs[:, t : t + 1], hidden, test_mode=True)
        hidden = step.hidden
        steps.append(step.q)
    assert torch.allclose(out.q, torch.cat(steps, dim=1), atol=1e-6)
    assert torch.allclose(out.hidden, hidden, atol=1e-6)


def test_representations_logits_and_selected_head_by_hand():
    agent = make_agent(1)
    inputs = torch.randn(2, 3, 6)
    out = agent(inputs, agent.init_hidden(2), test_mode=True)
    with torch.no_grad():
        w1, b1 = agent.subtask_fc1.weight, agent.subtask_fc1.bias
        w2, b2 = agent.subtask_fc2.weight, agent.subtask_fc2.bias
        e, g, _ = agent.encode(inputs, agent.init_hidden(2))
        for k in range(4):
            one_hot = torch.zeros(4)
            one_hot[k] = 1
            phi_k = torch.tanh(w2 @ torch.relu(w1 @ one_hot + b1) + b2)
            assert torch.allclose(agent.subtask_representations()[k], phi_k, atol=1e-6)
            for n in range(2):
                for t in range(3):
                    assert out.logits[n, t, k].item() == pytest.approx(float(e[n, t] @ phi_k), abs=1e-5)
        for n in range(2):
            for t in range(3):
                k = int(out.logits[n, t].argmax())
                assert out.selection[n, t].tolist() == [float(j == k) for j in range(4)]
                phi_k = agent.subtask_representations()[k]
                w_k = agent.hyper_w(phi_k).view(8, 3)
                b_k = agent.hyper_b(phi_k)
                assert torch.allclose(out.q[n, t], g[n, t] @ w_k + b_k, atol=1e-5)


def test_straight_through_forward_is_one_hot_and_gradient_is_the_softmax_one():
    scores = torch.tensor([[0.5, 2.0, -1.0]], requires_grad=True)
    values = torch.tensor([1.0, 3.0, -2.0])
    chosen = straight_through_onehot(scores)
    assert chosen.tolist() == [[0.0, 1.0, 0.0]]
    (chosen * values).sum().backward()
    # d/dl_j sum_k softmax_k v_k = p_j (v_j - sum_k p_k v_k)
    p = [math.exp(s) for s in (0.5, 2.0, -1.0)]
    p = [x / sum(p) for x in p]
    mean_v = sum(pk * vk for pk, vk in zip(p, (1.0, 3.0, -2.0)))
    expected = [pj * (vj - mean_v) for pj, vj in zip(p, (1.0, 3.0, -2.0))]
    assert scores.grad[0].tolist() == pytest.approx(expected, abs=1e-6)


def test_gumbel_selection_samples_the_softmax_and_test_mode_is_argmax():
    torch.manual_seed(0)
    logits = torch.tensor([0.0, math.log(3.0)]).expand(40000, 2)
    picks = select_subtasks(logits, test_mode=False)
    assert ((picks == 0) | (picks == 1)).all() and (picks.sum(-1) == 1).all()
    assert picks[:, 1].mean().item() == pytest.approx(0.75, abs=0.01)
    assert (select_subtasks(logits, test_mode=True)[:, 1] == 1).all()


def test_training_selection_sends_gradient_to_selector_and_representations():
    agent = make_agent(2)
    out = agent(torch.randn(4, 3, 6), agent.init_hidden(4), test_mode=False)
    assert set(out.selection.unique().tolist()) <= {0.0, 1.0}
    assert (out.selection.sum(-1) == 1).all()
    out.q.sum().backward()
    for name in ("traj_fc", "traj_out", "subtask_fc1", "subtask_fc2", "hyper_w", "policy_fc"):
        assert getattr(agent, name).weight.grad.abs().sum() > 0, name


def test_decoder_gives_representations_no_gradient():
    agent = make_agent(3)
    # argmax selection carries no gradient, so only the (detached) decoder path remains
    out = agent(torch.randn(4, 3, 6), agent.init_hidden(4), test_mode=True)
    out.q.sum().backward()
    assert agent.hyper_w.weight.grad.abs().sum() > 0 and agent.policy_fc.weight.grad.abs().sum() > 0
    assert agent.subtask_fc1.weight.grad is None and agent.subtask_fc2.weight.grad is None
    assert agent.traj_fc.weight.grad is None


def test_flax_default_init():
    agent = make_agent(4, input_shape=400, hidden_dim=64)
    assert agent.traj_fc.weight.std().item() == pytest.approx(math.sqrt(1 / 400), rel=0.05)
    assert all((p == 0).all() for n, p in agent.named_parameters() if "bias" in n)
    with pytest.raises(ValueError, match="n_subtasks"):
        make_agent(n_subtasks=0)
