import copy

import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch
from tests_support import TINY_INFO, assert_same_networks, build_learner, random_batch

INFO = TINY_INFO


def make_learner(**overrides):
    settings = dict(rnn_hidden_dim=16, mixing_embed_dim=8, hypernet_embed=16, learner_log_interval=0)
    settings.update(overrides)
    return build_learner(INFO, **settings)


def make_batch(scheme, groups, preprocess, seed=0, lengths=(3, 2)):
    return random_batch(scheme, groups, preprocess, seed, lengths, options=False)


def test_loss_falls_on_a_fixed_batch():
    torch.manual_seed(0)
    learner, scheme, groups, preprocess = make_learner(target_update_interval=10_000, lr=0.005)
    batch = make_batch(scheme, groups, preprocess)
    losses = [learner.train(batch, t_env=i)["loss"] for i in range(60)]
    assert losses[-1] < 0.1 * losses[0]


def test_loss_equals_hand_computed_double_q_td():
    torch.manual_seed(1)
    learner, scheme, groups, preprocess = make_learner(mixer="vdn", gamma=0.5)
    batch = make_batch(scheme, groups, preprocess)
    # make the target net differ from the online net so that double Q matters
    with torch.no_grad():
        for p in learner.target_mac.agent.parameters():
            p.add_(torch.randn_like(p) * 0.5)
    with torch.no_grad():
        learner.mac.init_hidden(2)
        q = learner.mac.forward(batch).q
        learner.target_mac.init_hidden(2)
        tq = learner.target_mac.forward(batch).q
    expected_sq, count = 0.0, 0
    for b, n in enumerate((3, 2)):
        for t in range(n):
            chosen = sum(q[b, t, i, batch["actions"][b, t, i, 0]] for i in range(2))
            online_next = q[b, t + 1].argmax(-1)
            boot = sum(tq[b, t + 1, i, online_next[i]] for i in range(2))
            done = float(batch["terminated"][b, t, 0])
            y = batch["reward"][b, t, 0] + 0.5 * (1 - done) * boot
            expected_sq += float((chosen - y) ** 2)
            count += 1
    stats = learner.train(batch, t_env=0)
    assert stats["loss"] == pytest.approx(expected_sq / count, rel=1e-5)


def test_double_q_target_uses_online_argmax():
    torch.manual_seed(2)
    learner, scheme, groups, preprocess = make_learner(mixer="vdn", gamma=1.0)
    batch = make_batch(scheme, groups, preprocess, lengths=(1, 1))
    batch.update({"terminated": np.zeros(2)}, ts=0)
    # online net prefers action 0 at t=1, target net values action 0 at 5 and others at 100
    with torch.no_grad():
        learner.mac.agent.fc2.weight.zero_()
        learner.mac.agent.fc2.bias.copy_(torch.tensor([1.0, 0.0, 0.0]))
        learner.target_mac.agent.fc2.weight.zero_()
        learner.target_mac.agent.fc2.bias.copy_(torch.tensor([5.0, 100.0, 100.0]))
    stats = learner.train(batch, t_env=0)
    rewards = batch["reward"][:, 0, 0]
    assert stats["target_mean"] == pytest.approx(float((rewards + 2 * 5.0).mean()), rel=1e-5)
    learner_nd, *_ = make_learner(mixer="vdn", gamma=1.0, double_q=False)
    learner_nd.mac.agent.load_state_dict(learner.mac.agent.state_dict())
    with torch.no_grad():
        learner_nd.target_mac.agent.load_state_dict(learner.target_mac.agent.state_dict())
        learner_nd.target_mac.agent.fc2.bias.copy_(torch.tensor([5.0, 100.0, 100.0]))
    stats_nd = learner_nd.train(batch, t_env=0)
    assert stats_nd["target_mean"] == pytest.approx(float((rewards + 2 * 100.0).mean()), rel=1e-5)


def test_unavailable_actions_never_bootstrap():
    learner, scheme, groups, preprocess = make_learner(mixer="vdn", gamma=1.0)
    batch = make_batch(scheme, groups, preprocess, lengths=(1, 1))
    batch.update({"terminated": np.zeros(2), "avail_actions": np.array([[[0, 0, 1]] * 2] * 2)}, ts=1)
    with torch.no_grad():
        learner.mac.agent.fc2.weight.zero_()
        learner.mac.agent.fc2.bias.copy_(torch.tensor([9.0, 9.0, 0.0]))
        learner.target_mac.agent.load_state_dict(learner.mac.agent.state_dict())
    stats = learner.train(batch, t_env=0)
    assert stats["target_mean"] == pytest.approx(float(batch["reward"][:, 0, 0].mean()), abs=1e-5)


def test_padding_does_not_change_the_loss():
    torch.manual_seed(3)
    learner, scheme, groups, preprocess = make_learner()
    batch = make_batch(scheme, groups, preprocess)
    noisy = EpisodeBatch(scheme, groups, 2, 4, data={k: v.clone() for k, v in batch.data.items()}, preprocess=preprocess)
    noisy.data["reward"][1, 2:] = 1e3  # after episode 1's end: masked
    other = copy.deepcopy(learner)
    assert learner.train(batch, 0)["loss"] == pytest.approx(other.train(noisy, 0)["loss"], rel=1e-6)


def test_target_sync_interval():
    learner, scheme, groups, preprocess = make_learner(target_update_interval=3)
    batch = make_batch(scheme, groups, preprocess)
    before = copy.deepcopy(learner.target_mac.agent.state_dict())
    learner.train(batch, 0)
    learner.train(batch, 0)
    assert all(torch.equal(before[k], v) for k, v in learner.target_mac.agent.state_dict().items())
    learner.train(batch, 0)
    online = learner.mac.agent.state_dict()
    assert all(torch.equal(online[k], v) for k, v in learner.target_mac.agent.state_dict().items())


def test_checkpoint_round_trip_and_shape_mismatch(tmp_path):
    from utils.checkpoint import CheckpointError

    learner, scheme, groups, preprocess = make_learner()
    learner.train(make_batch(scheme, groups, preprocess), 0)
    learner.save_models(tmp_path)
    fresh, *_ = make_learner()
    fresh.load_models(tmp_path)
    assert_same_networks(learner, fresh)
    assert fresh.n_updates == 1
    assert fresh.optimiser.state_dict()["state"].keys() == learner.optimiser.state_dict()["state"].keys()
    wider, *_ = make_learner(rnn_hidden_dim=32)
    with pytest.raises(CheckpointError, match=r"tensor 'agent.fc1.weight' has shape \(16, 6\)"):
        wider.load_models(tmp_path)
    (tmp_path / "learner.pt").write_bytes((tmp_path / "learner.pt").read_bytes()[:100])
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        fresh.load_models(tmp_path)
