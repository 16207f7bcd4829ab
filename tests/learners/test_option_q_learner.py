import math

import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch
from learners.option_losses import individual_option_advantage, option_kl_loss_eq5
from modules.mixers.vdn_state import VDNStateMixer
from tests_support import build_learner, make_args

INFO = {"n_agents": 2, "n_actions": 3, "obs_shape": 4, "state_shape": 5, "episode_limit": 3}
LENGTHS = (3, 2)  # episode 0 is truncated by the time limit (bootstraps), episode 1 terminates


def make_learner(**overrides):
    settings = dict(mac="option_mac", agent="option_rnn", learner="option_q_learner", n_options=2, rnn_hidden_dim=16,
                    mixing_embed_dim=8, hypernet_embed=16, learner_log_interval=0)
    settings.update(overrides)
    return build_learner(INFO, **settings)


def make_batch(scheme, groups, preprocess, seed=0) -> EpisodeBatch:
    rng = np.random.default_rng(seed)
    n = len(LENGTHS)
    batch = EpisodeBatch(scheme, groups, n, INFO["episode_limit"] + 1, preprocess=preprocess)
    options = rng.integers(0, 2, size=(n, 5, 2))  # options[:, t] = o_t; o_{-1} in column 0
    for t in range(INFO["episode_limit"] + 1):
        active = np.array([t < k for k in LENGTHS])
        batch.update({"obs": rng.normal(size=(n, 2, 4)), "state": rng.normal(size=(n, 5)),
                      "avail_actions": np.ones((n, 2, 3))}, ts=t)
        if t < INFO["episode_limit"]:
            batch.update({"actions": rng.integers(0, 3, size=(n, 2)), "reward": rng.normal(size=n),
                          "terminated": np.array([t == k - 1 and k < INFO["episode_limit"] for k in LENGTHS]),
                          "filled": active, "prev_options": options[:, t], "options": options[:, t + 1]}, ts=t)
    return batch


def perturb_targets(learner, scale=0.5):
    with torch.no_grad():
        for p in learner.target_mac.agent.parameters():
            p.add_(torch.randn_like(p) * scale)


def forward_both(learner, batch):
    with torch.no_grad():
        learner.mac.init_hidden(batch.batch_size)
        qa, qo = learner.mac.forward(batch)
        learner.target_mac.init_hidden(batch.batch_size)
        tqa, tqo = learner.target_mac.forward(batch)
    return qa, qo, tqa, tqo


def test_loss_shapes_and_total_is_eq7():
    torch.manual_seed(0)
    learner, *rest = make_learner(beta_omega=0.3, beta_lambda=0.2)
    out, stats = learner.compute_losses(make_batch(*rest))
    for key in ("loss", "loss_td", "loss_omega", "loss_lambda"):
        assert out[key].shape == ()
    for key in ("td_error_abs", "q_abs_max", "option_td_error_abs", "option_value_taken_mean", "option_target_mean"):
        assert isinstance(stats[key], float)
    expected = out["loss_td"] + 0.3 * out["loss_omega"] + 0.2 * out["loss_lambda"]
    assert out["loss"].item() == pytest.approx(expected.item(), rel=1e-6)


def test_advantage_is_non_positive_and_zero_at_greedy_option():
    q = torch.tensor([[1.0, 3.0, -2.0], [0.5, 0.5, 0.1]])
    a = individual_option_advantage(q)
    assert torch.allclose(a, torch.tensor([[-2.0, 0.0, -5.0], [0.0, 0.0, -0.4]]))
    q = torch.randn(4, 6, 3, 5)
    a = individual_option_advantage(q)
    assert (a <= 0).all()
    assert torch.equal(a.gather(-1, q.argmax(-1, keepdim=True)), torch.zeros(4, 6, 3, 1))


def test_kl_zero_for_equal_distributions_positive_otherwise_and_masked():
    same = torch.tensor([1.0, 2.0, 0.0]).expand(1, 3, 2, 3)  # [B=1, T+1=3, N=2, O=3]
    assert option_kl_loss_eq5(same, torch.ones(1, 2), kappa=1.0).item() == pytest.approx(0.0, abs=1e-7)
    q = same.clone()
    q[0, 2, 0] = torch.tensor([0.0, 0.0, 0.0])
    p = torch.softmax(torch.tensor([1.0, 2.0, 0.0]) / 2.0, -1)
    kl = float((p * (p / (1 / 3)).log()).sum())  # agent 0 at pair (1, 2); agent 1 equal
    assert option_kl_loss_eq5(q, torch.ones(1, 2), kappa=2.0).item() == pytest.approx(kl / 2, rel=1e-5)
    # the changing pair crosses an episode end: masked out
    assert option_kl_loss_eq5(q, torch.tensor([[1.0, 0.0]]), kappa=2.0).item() == pytest.approx(0.0, abs=1e-7)


def test_td_loss_equals_hand_computed():
    torch.manual_seed(1)
    learner, *rest = make_learner(mixer="vdn", gamma=0.5)
    batch = make_batch(*rest)
    perturb_targets(learner)
    qa, _, tqa, _ = forward_both(learner, batch)
    expected, count = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n):
            chosen = sum(qa[b, t, i, batch["prev_options"][b, t, i, 0], batch["actions"][b, t, i, 0]] for i in range(2))
            boot = 0.0
            for i in range(2):
                o = batch["options"][b, t, i, 0]  # the option chosen at t runs at t+1
                u_star = qa[b, t + 1, i, o].argmax()
                boot += tqa[b, t + 1, i, o, u_star]
            y = batch["reward"][b, t, 0] + 0.5 * (1 - float(batch["terminated"][b, t, 0])) * boot
            expected += float((chosen - y) ** 2)
            count += 1
    assert learner.compute_losses(batch)[0]["loss_td"].item() == pytest.approx(expected / count, rel=1e-5)


@pytest.mark.parametrize("value_loss", ["advantage", "q"])
def test_option_loss_equals_hand_computed(value_loss):
    torch.manual_seed(2)
    learner, *rest = make_learner(mixer="vdn", option_mixer="vdn", gamma=0.5, option_value_loss=value_loss)
    batch = make_batch(*rest)
    perturb_targets(learner)
    _, qo, _, tqo = forward_both(learner, batch)

    def value(q, o):
        return q[o] - (q.max() if value_loss == "advantage" else 0.0)

    expected, count = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n):
            chosen = sum(value(qo[b, t, i], batch["options"][b, t, i, 0]) for i in range(2))
            boot = 0.0
            for i in range(2):
                # o_{t+1} is stored where t+1 is a transition, else the online greedy option
                o_next = batch["options"][b, t + 1, i, 0] if t + 1 < n else qo[b, t + 1, i].argmax()
                boot += value(tqo[b, t + 1, i], o_next)
            y = batch["reward"][b, t, 0] + 0.5 * (1 - float(batch["terminated"][b, t, 0])) * boot
            expected += float((chosen - y) ** 2)
            count += 1
    assert learner.compute_losses(batch)[0]["loss_omega"].item() == pytest.approx(expected / count, rel=1e-5)


def test_lambda_loss_equals_hand_computed():
    torch.manual_seed(3)
    learner, *rest = make_learner(kappa=0.5)
    batch = make_batch(*rest)
    _, qo, _, _ = forward_both(learner, batch)
    total, pairs = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n - 1):
            for i in range(2):
                p, q = torch.softmax(qo[b, t, i] / 0.5, -1), torch.softmax(qo[b, t + 1, i] / 0.5, -1)
                total += float((p * (p.log() - q.log())).sum())
            pairs += 1
    assert learner.compute_losses(batch)[0]["loss_lambda"].item() == pytest.approx(total / pairs, rel=1e-5)


def grads_after(learner, batch, term):
    learner.optimiser.zero_grad()
    learner.compute_losses(batch)[0][term].backward()
    named = {"action_head": learner.mac.agent.fc2, "option_head": learner.mac.agent.fc_option,
             "trunk": learner.mac.agent.rnn, "phi": learner.mixer, "psi": learner.option_mixer}
    return {name: sum(float(p.grad.abs().sum()) if p.grad is not None else 0.0 for p in module.parameters())
            for name, module in named.items()}


def test_gradient_routing():
    torch.manual_seed(4)
    learner, *rest = make_learner()
    batch = make_batch(*rest)
    td = grads_after(learner, batch, "loss_td")
    assert td["option_head"] == 0.0 and td["psi"] == 0.0
    assert td["action_head"] > 0 and td["trunk"] > 0 and td["phi"] > 0
    omega = grads_after(learner, batch, "loss_omega")
    assert omega["action_head"] == 0.0 and omega["phi"] == 0.0
    assert omega["option_head"] > 0 and omega["trunk"] > 0 and omega["psi"] > 0
    kl = grads_after(learner, batch, "loss_lambda")
    assert kl["action_head"] == 0.0 and kl["phi"] == 0.0 and kl["psi"] == 0.0
    assert kl["option_head"] > 0 and kl["trunk"] > 0


def test_train_logs_each_term_and_loss_falls():
    torch.manual_seed(5)
    learner, *rest = make_learner(target_update_interval=10_000, lr=0.003)
    batch = make_batch(*rest)
    losses = [learner.train(batch, t_env=i, episode_num=0) for i in range(100)]
    for key in ("loss", "loss_td", "loss_omega", "loss_lambda", "option_td_error_abs"):
        assert len(learner.logger.values(key)) == 100
    assert losses[-1]["loss_td"] < 0.1 * losses[0]["loss_td"]
    assert losses[-1]["loss_omega"] < 0.1 * losses[0]["loss_omega"]


def test_targets_sync_all_three_networks_and_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(6)
    learner, *rest = make_learner(target_update_interval=2)
    batch = make_batch(*rest)
    for i in range(2):
        learner.train(batch, t_env=i, episode_num=0)
    for online, target in ((learner.mac.agent, learner.target_mac.agent), (learner.mixer, learner.target_mixer),
                           (learner.option_mixer, learner.target_option_mixer)):
        assert all(torch.equal(a, b) for a, b in zip(online.state_dict().values(), target.state_dict().values()))
    learner.save_models(tmp_path)
    other, *_ = make_learner(target_update_interval=2)
    other.load_models(tmp_path)
    assert other.n_updates == 2
    assert all(torch.equal(a, b) for a, b in zip(learner.option_mixer.state_dict().values(),
                                                 other.option_mixer.state_dict().values()))


def test_psi_class_follows_phi_with_a_state_value_for_vdn():
    learner, *_ = make_learner(mixer="vdn")
    assert isinstance(learner.option_mixer, VDNStateMixer)
    assert type(make_learner(mixer="qmix")[0].option_mixer).__name__ == "QMixer"
    with pytest.raises(ValueError, match="option_mixer"):
        make_learner(option_mixer="nope")
    with pytest.raises(ValueError, match="option_value_loss"):
        make_learner(option_value_loss="nope")


def test_vdn_state_mixer_adds_a_state_value():
    args = make_args(mixing_embed_dim=4, mixer_init_scale=1.0)
    mixer = VDNStateMixer(3, 2, args)
    qs, states = torch.tensor([[[-1.0, -2.0, 0.0]]]), torch.tensor([[[0.3, -0.7]]])
    assert mixer(qs, states).item() == pytest.approx(-3.0 + mixer.value(states).item())
    assert not math.isclose(mixer.value(states).item(), 0.0)
