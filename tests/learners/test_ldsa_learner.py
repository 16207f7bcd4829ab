import copy
import math

import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch
from learners.ldsa_learner import selection_stability, subtask_diversity
from tests_support import TINY_INFO, assert_same_networks, build_learner, random_batch

INFO = TINY_INFO


def make_learner(**overrides):
    settings = dict(rnn_hidden_dim=8, subtask_dim=4, n_subtasks=3, mixing_embed_dim=8, hypernet_embed=16,
                    learner_log_interval=0, mac="ldsa_mac", agent="ldsa", learner="ldsa_learner")
    settings.update(overrides)
    return build_learner(INFO, **settings)


def make_batch(scheme, groups, preprocess, seed=0, lengths=(3, 2)):
    return random_batch(scheme, groups, preprocess, seed, lengths, options=True)


def test_subtask_diversity_by_hand():
    phi = torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], requires_grad=True)
    d = subtask_diversity(phi)
    # ordered pairs: 2 * (|e1-e2|^2 + |e1|^2 + |e2|^2) = 2 * (2 + 1 + 1) = 8, over K(K-1) = 6
    assert d.item() == pytest.approx(8 / 6)
    d.backward()
    # dD/dphi_k = 2/(K(K-1)) sum_k' (phi_k - phi_k'): the stop-gradient keeps only one side
    expected = [[2 / 3, -1 / 3], [-1 / 3, 2 / 3], [-1 / 3, -1 / 3]]
    assert phi.grad.tolist() == [pytest.approx(row) for row in expected]
    assert subtask_diversity(torch.ones(1, 3)).item() == 0.0


def test_selection_stability_by_hand_with_padding_masked():
    l3 = math.log(3.0)
    logits = torch.tensor([
        [[[0.0, 0.0]], [[l3, 0.0]], [[0.0, l3]]],
        [[[l3, 0.0]], [[0.0, 0.0]], [[100.0, -100.0]]],  # last step is padding
    ], requires_grad=True)
    mask = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0]])
    h = selection_stability(logits, mask)
    # p: (.5,.5) -> (.75,.25) -> (.25,.75) in episode 0; (.75,.25) -> (.5,.5) in episode 1
    pairs = [-(0.5 * math.log(0.75) + 0.5 * math.log(0.25)),
             -(0.75 * math.log(0.25) + 0.25 * math.log(0.75)),
             math.log(2.0)]
    assert h.item() == pytest.approx(sum(pairs) / 3)
    h.backward()
    # only the later step of a pair gets gradient; the padding step gets none
    assert (logits.grad[:, 0] == 0).all() and (logits.grad[1, 2] == 0).all()
    # d/dl_t of -sum_k q_k log p_k = p_t - q: episode 0, t = 1 with q = (.5,.5)
    assert logits.grad[0, 1, 0].tolist() == pytest.approx([(0.75 - 0.5) / 3, (0.25 - 0.5) / 3])
    other = logits.detach().clone()
    other[1, 2] = torch.tensor([-50.0, 50.0])
    assert selection_stability(other, mask).item() == pytest.approx(h.item())


def test_total_loss_is_td_minus_diversity_plus_stability_by_hand():
    torch.manual_seed(1)
    learner, scheme, groups, preprocess = make_learner(mixer="vdn", gamma=0.5, lambda_phi=0.5, lambda_h=0.25)
    batch = make_batch(scheme, groups, preprocess)
    with torch.no_grad():
        for p in learner.target_mac.agent.parameters():
            p.add_(torch.randn_like(p) * 0.5)
        # heads that ignore phi make every subtask's Q equal, so the Gumbel draw cannot change the TD loss
        for mac in (learner.mac, learner.target_mac):
            mac.agent.hyper_w.weight.zero_()
            mac.agent.hyper_b.weight.zero_()
        learner.mac.init_hidden(2)
        out = learner.mac.forward(batch, test_mode=True)
        learner.target_mac.init_hidden(2)
        tq = learner.target_mac.forward(batch, test_mode=True).q
        phi = learner.mac.agent.subtask_representations()
    q, p = out.q, out.logits.softmax(-1)
    td_sq, td_count, ce, ce_count = 0.0, 0, 0.0, 0
    for b, n in enumerate((3, 2)):
        for t in range(n):
            chosen = sum(q[b, t, i, batch["actions"][b, t, i, 0]] for i in range(2))
            online_next = q[b, t + 1].argmax(-1)
            boot = sum(tq[b, t + 1, i, online_next[i]] for i in range(2))
            y = batch["reward"][b, t, 0] + 0.5 * (1 - float(batch["terminated"][b, t, 0])) * boot
            td_sq += float((chosen - y) ** 2)
            td_count += 1
            if t > 0:
                for i in range(2):
                    ce -= float((p[b, t - 1, i] * p[b, t, i].log()).sum())
                    ce_count += 1
    diversity = sum(float(((phi[k] - phi[j]) ** 2).sum()) for k in range(3) for j in range(3)) / 6
    stats = learner.train(batch, t_env=0)
    assert stats["loss_td"] == pytest.approx(td_sq / td_count, rel=1e-5)
    assert stats["subtask_diversity"] == pytest.approx(diversity, rel=1e-5)
    assert stats["selection_stability"] == pytest.approx(ce / ce_count, rel=1e-5)
    assert stats["loss"] == pytest.approx(td_sq / td_count - 0.5 * diversity + 0.25 * ce / ce_count, rel=1e-5)


def test_subtask_max_share_counts_filled_rollout_steps():
    learner, scheme, groups, preprocess = make_learner()
    batch = make_batch(scheme, groups, preprocess)
    batch.data["options"][:] = 2
    batch.data["options"][0, 0] = torch.tensor([[0], [1]])
    # 10 filled agent-steps, 8 of them subtask 2; the padding's options are never counted
    assert learner.train(batch, 0)["subtask_max_share"] == pytest.approx(0.8)
    assert learner.logger.values("subtask_max_share") == [pytest.approx(0.8)]


def test_padding_does_not_change_the_loss():
    torch.manual_seed(3)
    learner, scheme, groups, preprocess = make_learner()
    batch = make_batch(scheme, groups, preprocess)
    noisy = EpisodeBatch(scheme, groups, 2, 4, data={k: v.clone() for k, v in batch.data.items()}, preprocess=preprocess)
    noisy.data["reward"][1, 2:] = 1e3
    noisy.data["obs"][1, 3:] = 1e3  # after episode 1's final observation (slot 2)
    other = copy.deepcopy(learner)
    torch.manual_seed(7)
    expected = learner.train(batch, 0)
    torch.manual_seed(7)  # the same Gumbel draws in both updates
    got = other.train(noisy, 0)
    for key in ("loss", "loss_td", "selection_stability"):
        assert got[key] == pytest.approx(expected[key], rel=1e-6), key


def test_loss_falls_and_checkpoint_round_trip(tmp_path):
    torch.manual_seed(0)
    learner, scheme, groups, preprocess = make_learner(target_update_interval=10_000, lambda_phi=0.0, lambda_h=0.0)
    batch = make_batch(scheme, groups, preprocess)
    losses = [learner.train(batch, t_env=i)["loss"] for i in range(100)]
    assert np.mean(losses[-10:]) < 0.2 * np.mean(losses[:10])
    learner.save_models(tmp_path)
    fresh, *_ = make_learner()
    fresh.load_models(tmp_path)
    assert_same_networks(learner, fresh)
    assert fresh.n_updates == 100
