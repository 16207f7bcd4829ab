import torch

from controllers.basic_controller import BasicMAC
from components.scheme import build_scheme
from tests_support import TINY_INFO, make_args, random_batch


def make_mac(**overrides):
    args = make_args(**{k: TINY_INFO[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")},
                     rnn_hidden_dim=8, **overrides)
    scheme, groups, preprocess = build_scheme(TINY_INFO, {})
    return BasicMAC(scheme, groups, args), random_batch(scheme, groups, preprocess, 0, (3, 2))


def test_inputs_are_agent_major_with_previous_action_and_id():
    mac, batch = make_mac(obs_last_action=True, obs_agent_id=True)
    n, a = TINY_INFO["n_agents"], TINY_INFO["n_actions"]
    flat, b, steps = mac._build_inputs(batch, None)
    assert (b, steps) == (2, batch.max_seq_length)
    assert flat.shape == (b * n, steps, TINY_INFO["obs_shape"] + a + n) and flat.is_contiguous()
    for episode in range(b):
        for agent in range(n):
            row = flat[episode * n + agent]
            for t in range(steps):
                previous = batch["actions_onehot"][episode, t - 1, agent] if t > 0 else torch.zeros(a)
                expected = torch.cat([batch["obs"][episode, t, agent], previous, torch.eye(n)[agent]])
                assert torch.equal(row[t], expected)
    # a single step is the same row of the sequence
    for t in (0, 2):
        step, _, one = mac._build_inputs(batch, t)
        assert one == 1 and torch.equal(step[:, 0], flat[:, t])


def test_forward_per_step_matches_the_sequence():
    mac, batch = make_mac(obs_last_action=True, obs_agent_id=True)
    with torch.no_grad():
        mac.init_hidden(2)
        sequence = mac.forward(batch).q
        mac.init_hidden(2)
        steps = [mac.forward(batch, t).q for t in range(batch.max_seq_length)]
    assert sequence.shape == (2, batch.max_seq_length, TINY_INFO["n_agents"], TINY_INFO["n_actions"])
    assert torch.allclose(torch.stack(steps, dim=1), sequence, atol=1e-6)
