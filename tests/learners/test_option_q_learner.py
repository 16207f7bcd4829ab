import copy
import math

import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch
from learners.option_losses import individual_option_advantage, option_kl_loss_eq5, option_loss_eq3
from modules.mixers.input import MixerInput
from modules.mixers.vdn import VDNMixer
from modules.mixers.vdn_state import VDNStateMixer
from tests_support import build_learner, make_args
from utils.config import build_config

INFO = {"n_agents": 2, "n_actions": 3, "obs_shape": 4, "state_shape": 5, "episode_limit": 3}
LENGTHS = (3, 2)  # episode 0 is truncated by the time limit (bootstraps), episode 1 terminates
# float32 losses against float64 references: a tolerance every CPU's float32 kernels meet
REL = 1e-4


def make_learner(**overrides):
    settings = dict(mac="option_mac", agent="option_rnn", learner="option_q_learner", n_options=2, rnn_hidden_dim=16,
                    mixing_embed_dim=8, hypernet_embed=16, learner_log_interval=0)
    settings.update(overrides)
    return build_learner(INFO, **settings)


def make_batch(scheme, groups, preprocess, seed=0) -> EpisodeBatch:
    """Random episodes of LENGTHS with some actions unavailable (the taken one always available)."""
    rng = np.random.default_rng(seed)
    n = len(LENGTHS)
    batch = EpisodeBatch(scheme, groups, n, INFO["episode_limit"] + 1, preprocess=preprocess)
    options = rng.integers(0, 2, size=(n, 5, 2))  # column t + 1 holds the option chosen at t; o_{-1} in column 0
    for t in range(INFO["episode_limit"] + 1):
        active = np.array([t < k for k in LENGTHS])
        actions = rng.integers(0, 3, size=(n, 2))
        avail = (rng.random((n, 2, 3)) < 0.6).astype(np.uint8)
        avail[np.arange(n)[:, None], np.arange(2)[None, :], actions] = 1
        batch.update({"obs": rng.normal(size=(n, 2, 4)), "state": rng.normal(size=(n, 5)), "avail_actions": avail}, ts=t)
        if t < INFO["episode_limit"]:
            batch.update({"actions": actions, "reward": rng.normal(size=n),
                          "terminated": np.array([t == k - 1 and k < INFO["episode_limit"] for k in LENGTHS]),
                          "filled": active, "prev_options": options[:, t], "options": options[:, t + 1]}, ts=t)
    assert (batch["avail_actions"] == 0).any()
    return batch


def perturb_targets(learner, scale=0.5):
    with torch.no_grad():
        for module in (learner.target_mac.agent, learner.target_mixer, learner.target_option_mixer):
            for p in module.parameters():
                p.add_(torch.randn_like(p) * scale)


def forward_both(learner, batch):
    """Online and target ``(q_actions, q_options)`` as float64, the inputs of every hand computation."""
    with torch.no_grad():
        learner.mac.init_hidden(batch.batch_size)
        out = learner.mac.forward(batch)
        learner.target_mac.init_hidden(batch.batch_size)
        target = learner.target_mac.forward(batch)
    qa, qo, tqa, tqo = out.q, out.option_q, target.q, target.option_q
    return qa.double(), qo.double(), tqa.double(), tqo.double()


def linear64(layer, x):
    return x @ layer.weight.detach().double().T + layer.bias.detach().double()


def mix_by_hand(mixer, qs, state) -> float:
    """A mixer on one transition in float64, written out from its formula: ``qs [N]``, ``state [S]``.

    VDN: sum_i q_i; VDN + V(s): sum_i q_i + V(s); QMIX: ELU(q . |W1(s)| + b1(s)) . |W2(s)| + b2(s).
    """
    name = type(mixer).__name__
    s = state.double()
    if name == "VDNMixer":
        return float(qs.sum())
    if name == "VDNStateMixer":
        return float(qs.sum() + linear64(mixer.value[2], torch.relu(linear64(mixer.value[0], s)))[0])
    assert name == "QMixer", name

    def two_layer(seq):
        return linear64(seq[2], torch.relu(linear64(seq[0], s)))

    w1 = two_layer(mixer.hyper_w1).abs().view(len(qs), mixer.embed_dim)
    hidden = torch.nn.functional.elu(qs @ w1 + linear64(mixer.hyper_b1, s))
    w2 = two_layer(mixer.hyper_w2).abs().view(mixer.embed_dim)
    return float(hidden @ w2 + two_layer(mixer.hyper_b2)[0])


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


def test_option_loss_eq3_regresses_the_mixed_advantage_of_the_executing_options_on_the_targets():
    """L_Omega with Psi = VDN on a [B=1, T=2, N=2, O=3] batch: A_tot_t = sum_i A^i(h_t, omega^i_t),
    the mean of (A_tot_t - y_t)^2 over the masked-in steps; no gradient reaches the targets."""
    values = torch.tensor([[[[0.0, -1.0, -2.0], [-0.5, 0.0, -3.0]],
                            [[-4.0, 0.0, -1.0], [0.0, -2.0, -0.25]]]], requires_grad=True)
    executing = torch.tensor([[[[1], [0]], [[2], [2]]]])
    targets = torch.tensor([[1.0, 5.0]], requires_grad=True)
    mask = torch.tensor([[1.0, 0.0]])
    omega = option_loss_eq3(values, executing, torch.zeros(1, 2, 4), targets, mask, VDNMixer(2, 4))
    assert torch.equal(omega.chosen, torch.tensor([[[-1.0, -0.5], [-1.0, -0.25]]]))
    assert torch.equal(omega.a_tot, torch.tensor([[-1.5, -1.25]]))
    assert torch.equal(omega.td_error, torch.tensor([[-2.5, -6.25]]))
    assert omega.loss.item() == pytest.approx(2.5**2)  # step 1 is masked out
    omega.loss.backward()
    assert targets.grad is None and values.grad[0, 0, 0, 1] == pytest.approx(-5.0)  # 2 (A_tot - y)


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


def td_loss_by_hand(learner, batch, gamma: float, executing: str = "prev_options", next_field: str = "options",
                     next_shift: int = 0) -> float:
    """eq. 6 over the filled transitions: ``executing[t]`` picks the option of Q^i(h_t, ., u_t),
    ``next_field[t + next_shift]`` the option of the bootstrap at t+1 (the paper: prev_options and
    options[t]); u* = online argmax over the actions available at t+1."""
    qa, _, tqa, _ = forward_both(learner, batch)
    total, count = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n):
            chosen = torch.stack([qa[b, t, i, batch[executing][b, t, i, 0], batch["actions"][b, t, i, 0]]
                                  for i in range(2)])
            boot = []
            for i in range(2):
                o = batch[next_field][b, min(t + next_shift, n - 1), i, 0]
                online = qa[b, t + 1, i, o].masked_fill(batch["avail_actions"][b, t + 1, i] == 0, -math.inf)
                boot.append(tqa[b, t + 1, i, o, online.argmax()])
            y = (float(batch["reward"][b, t, 0]) + gamma * (1 - float(batch["terminated"][b, t, 0]))
                 * mix_by_hand(learner.target_mixer, torch.stack(boot), batch["state"][b, t + 1]))
            total += (mix_by_hand(learner.mixer, chosen, batch["state"][b, t]) - y) ** 2
            count += 1
    return total / count


@pytest.mark.parametrize("mixer", ["vdn", "qmix"])
def test_td_loss_equals_hand_computed(mixer):
    torch.manual_seed(1)
    learner, *rest = make_learner(mixer=mixer, gamma=0.5, mixer_init_scale=1.0)
    batch = make_batch(*rest)
    perturb_targets(learner)
    got = learner.compute_losses(batch)[0]["loss_td"].item()
    assert got == pytest.approx(td_loss_by_hand(learner, batch, 0.5), rel=REL)
    # the test can tell: bootstrapping under the executing option instead is a different number
    assert got != pytest.approx(td_loss_by_hand(learner, batch, 0.5, next_field="prev_options"), rel=10 * REL)


def option_loss_by_hand(learner, batch, gamma: float, value_loss: str, chosen_field: str = "prev_options",
                        next_field: str = "options", next_shift: int = 0) -> float:
    """eq. 3 over the filled transitions with Psi and PsiBar written out (``mix_by_hand``): the value
    of ``chosen_field[t]`` at h_t against r_t + gamma (1 - d_t) of ``next_field[t + next_shift]`` at
    hBar_{t+1}. Algorithm 1's tuple: chosen = prev_options[t] (executed u_t), next = options[t]."""
    _, qo, _, tqo = forward_both(learner, batch)

    def value(q, o):
        return q[o] - (q.max() if value_loss == "advantage" else 0.0)

    total, count = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n):
            chosen = torch.stack([value(qo[b, t, i], batch[chosen_field][b, t, i, 0]) for i in range(2)])
            # the old reading's o_{t+1} at the final slot of a truncated episode: the online greedy option
            nxt = torch.stack([value(tqo[b, t + 1, i], batch[next_field][b, t + next_shift, i, 0]
                                     if t + next_shift < n else qo[b, t + 1, i].argmax()) for i in range(2)])
            y = (float(batch["reward"][b, t, 0]) + gamma * (1 - float(batch["terminated"][b, t, 0]))
                 * mix_by_hand(learner.target_option_mixer, nxt, batch["state"][b, t + 1]))
            total += (mix_by_hand(learner.option_mixer, chosen, batch["state"][b, t]) - y) ** 2
            count += 1
    return total / count


@pytest.mark.parametrize("value_loss", ["advantage", "q"])
@pytest.mark.parametrize("mixer, option_mixer", [("vdn", "vdn"), ("vdn", ""), ("qmix", "")])
def test_option_loss_equals_hand_computed(value_loss, mixer, option_mixer):
    torch.manual_seed(2)
    learner, *rest = make_learner(mixer=mixer, option_mixer=option_mixer, gamma=0.5, option_value_loss=value_loss,
                                  mixer_init_scale=1.0)
    assert type(learner.option_mixer).__name__ == {"vdn": "VDNMixer", "": {"vdn": "VDNStateMixer",
                                                                           "qmix": "QMixer"}[mixer]}[option_mixer]
    batch = make_batch(*rest)
    perturb_targets(learner)
    got = learner.compute_losses(batch)[0]["loss_omega"].item()
    assert got == pytest.approx(option_loss_by_hand(learner, batch, 0.5, value_loss), rel=REL)
    # the previous reading (the option chosen at t against the one chosen at t+1) is another number
    old = option_loss_by_hand(learner, batch, 0.5, value_loss, chosen_field="options", next_shift=1)
    assert got != pytest.approx(old, rel=10 * REL)


def kl_by_hand(qo: torch.Tensor, kappa: float, reverse: bool = False) -> float:
    """eq. 5 in float64: mean over consecutive transition pairs of one episode of sum_i KL(p_t || p_{t+1})."""
    total, pairs = 0.0, 0
    for b, n in enumerate(LENGTHS):
        for t in range(n - 1):
            for i in range(2):
                p, q = torch.softmax(qo[b, t, i] / kappa, -1), torch.softmax(qo[b, t + 1, i] / kappa, -1)
                p, q = (q, p) if reverse else (p, q)
                total += float((p * (p.log() - q.log())).sum())
            pairs += 1
    return total / pairs


def test_lambda_loss_equals_hand_computed():
    torch.manual_seed(3)
    learner, *rest = make_learner(kappa=0.05, n_options=4)
    batch = make_batch(*rest)
    _, qo, _, _ = forward_both(learner, batch)
    got = learner.compute_losses(batch)[0]["loss_lambda"].item()
    assert got == pytest.approx(kl_by_hand(qo, 0.05), rel=REL)
    assert got != pytest.approx(kl_by_hand(qo, 0.05, reverse=True), rel=10 * REL)


def test_padding_and_masked_slots_do_not_change_the_losses():
    """Episodes padded to a longer row, with garbage after each episode's final slot, give the
    same loss terms (and the same update) as the tight batch."""
    torch.manual_seed(7)
    learner, scheme, groups, preprocess = make_learner(mixer="qmix")
    batch = make_batch(scheme, groups, preprocess)
    padded = EpisodeBatch(scheme, groups, 2, batch.max_seq_length + 3, preprocess=preprocess)
    rng = np.random.default_rng(1)
    for field, value in batch.data.items():
        noise = rng.normal(size=padded.data[field].shape) * 100
        padded.data[field][:] = torch.as_tensor(noise).abs().to(value.dtype) if value.dtype != torch.float32 \
            else torch.as_tensor(noise, dtype=torch.float32)
    padded.data["filled"][:] = 0
    padded.data["options"] %= 2
    padded.data["prev_options"] %= 2
    padded.data["actions"] %= 3
    for b, n in enumerate(LENGTHS):
        for field, value in batch.data.items():
            padded.data[field][b, : n + 1] = value[b, : n + 1]
    other = copy.deepcopy(learner)
    tight, _ = learner.compute_losses(batch)
    loose, _ = other.compute_losses(padded)
    for key in ("loss_td", "loss_omega", "loss_lambda"):
        assert loose[key].item() == pytest.approx(tight[key].item(), rel=1e-5), key
    learner.train(batch, 0)
    other.train(padded, 0)
    for a, b in zip(learner.params, other.params):
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-6)


def chain_batch(scheme, groups, preprocess, rng, n_episodes: int = 16, length: int = 3) -> EpisodeBatch:
    """A chain task where only option 0's action head earns reward.

    Observation and state at step t are one-hots of t (so V(s_t) can carry each step's value and
    the option values need not); the option that executes each step is uniform at
    random, and the action it takes is 1 under option 0 and 0 otherwise; reward = number of agents
    that took action 1. So executing option 0 is worth exactly 1 more than any other option at any
    step, and the option chosen at t (which only acts from t+1 on) is worth nothing at t.
    """
    limit = INFO["episode_limit"]
    assert length <= limit
    batch = EpisodeBatch(scheme, groups, n_episodes, limit + 1, preprocess=preprocess)
    chosen = rng.integers(0, 2, size=(n_episodes, length + 1, 2))  # column t + 1: chosen at t; column 0: o_{-1}
    for t in range(limit + 1):
        batch.update({"obs": np.broadcast_to(np.eye(4)[t], (n_episodes, 2, 4)),
                      "state": np.broadcast_to(np.eye(5)[t], (n_episodes, 5)),
                      "avail_actions": np.ones((n_episodes, 2, 3))}, ts=t)
        if t < length:
            actions = (chosen[:, t] == 0).astype(np.int64)
            batch.update({"actions": actions, "reward": actions.sum(1).astype(np.float32),
                          "terminated": np.full(n_episodes, t == length - 1), "filled": np.ones(n_episodes),
                          "prev_options": chosen[:, t], "options": chosen[:, t + 1]}, ts=t)
    return batch


@pytest.mark.parametrize("mixer", ["vdn", "qmix"])
def test_option_values_learn_which_option_earns_the_reward(mixer):
    """L_Omega alone (beta_lambda 0) must rank option 0 first by about the 1 it earns per step.

    Under the previous pairing (the option chosen at t scored on r_t, which it did not cause)
    the learned gap stays near 0 and this fails.
    """
    torch.manual_seed(8)
    rng = np.random.default_rng(8)
    learner, *rest = make_learner(mixer=mixer, beta_lambda=0.0, lr=0.01, gamma=0.9, target_update_interval=20)
    for step in range(300):
        learner.train(chain_batch(*rest, rng), step)
    _, qo, _, _ = forward_both(learner, chain_batch(*rest, rng))
    gap = (qo[:, :3, :, 0] - qo[:, :3, :, 1]).mean(dim=0)  # [step, agent] over the episodes' transitions
    assert (gap > 0.5).all(), gap


def grads_after(learner, batch, term):
    learner.optimiser.zero_grad()
    learner.compute_losses(batch)[0][term].backward()
    agent = learner.mac.agent
    named = {"action_head": [agent.fc2], "option_head": [agent.fc_option], "trunk": [agent.fc1, agent.rnn],
             "phi": [learner.mixer], "psi": [learner.option_mixer]}
    return {name: sum(float(p.grad.abs().sum()) if p.grad is not None else 0.0
                      for module in modules for p in module.parameters())
            for name, modules in named.items()}


@pytest.mark.parametrize("option_trunk_grad", [False, True])
def test_gradient_routing(option_trunk_grad):
    """Eq. 7 (L_TD(theta) + L_Omega(Psi) + L_lambda(Psi)): by default only L_TD reaches the trunk;
    ``option_trunk_grad`` lets the option terms reach it too."""
    torch.manual_seed(4)
    learner, *rest = make_learner(option_trunk_grad=option_trunk_grad)
    batch = make_batch(*rest)
    td = grads_after(learner, batch, "loss_td")
    assert td["option_head"] == 0.0 and td["psi"] == 0.0
    assert td["action_head"] > 0 and td["trunk"] > 0 and td["phi"] > 0
    omega = grads_after(learner, batch, "loss_omega")
    assert omega["action_head"] == 0.0 and omega["phi"] == 0.0
    assert omega["option_head"] > 0 and omega["psi"] > 0
    assert (omega["trunk"] > 0) == option_trunk_grad
    kl = grads_after(learner, batch, "loss_lambda")
    assert kl["action_head"] == 0.0 and kl["phi"] == 0.0 and kl["psi"] == 0.0
    assert kl["option_head"] > 0
    assert (kl["trunk"] > 0) == option_trunk_grad


def test_option_trunk_grad_changes_no_value():
    """The detached trunk only stops gradients: every loss and statistic is the same."""
    values = []
    for flag in (False, True):
        torch.manual_seed(4)
        learner, *rest = make_learner(option_trunk_grad=flag)
        terms, stats = learner.compute_losses(make_batch(*rest))
        values.append(({k: v.item() for k, v in terms.items()}, stats))
    assert values[0] == values[1]


def test_train_logs_each_term_and_loss_falls():
    torch.manual_seed(5)
    learner, *rest = make_learner(target_update_interval=10_000, lr=0.003)
    batch = make_batch(*rest)
    losses = [learner.train(batch, t_env=i) for i in range(100)]
    for key in ("loss", "loss_td", "loss_omega", "loss_lambda", "option_td_error_abs"):
        assert len(learner.logger.values(key)) == 100
    assert losses[-1]["loss_td"] < 0.1 * losses[0]["loss_td"]
    assert losses[-1]["loss_omega"] < 0.1 * losses[0]["loss_omega"]


def test_targets_sync_all_three_networks_and_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(6)
    learner, *rest = make_learner(target_update_interval=2)
    batch = make_batch(*rest)
    for i in range(2):
        learner.train(batch, t_env=i)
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
    inputs = MixerInput(qs, states, torch.zeros(1, 1, 3, 2), torch.zeros_like(qs))
    assert mixer(inputs).item() == pytest.approx(-3.0 + mixer.value(states).item())
    assert not math.isclose(mixer.value(states).item(), 0.0)


@pytest.mark.parametrize("value_loss", ["advantage", "q"])
def test_greedy_and_stored_option_targets_differ_exactly_where_the_stored_option_is_not_greedy(value_loss):
    """``option_target=greedy`` bootstraps on argmax_o QBar_Omega(hBar_{t+1}, o) (the target's, not the
    online net's): its targets equal the stored option's wherever every agent's stored omega_{t+1}
    is that argmax or the transition terminates, and differ everywhere else."""
    torch.manual_seed(9)
    stored, *rest = make_learner(option_mixer="vdn", mixer="vdn", n_options=3, option_value_loss=value_loss)
    greedy = copy.deepcopy(stored)
    greedy.args.option_target = "greedy"
    perturb_targets(stored)
    greedy.target_mac.agent.load_state_dict(stored.target_mac.agent.state_dict())
    differs = []
    for seed in range(6):
        batch = make_batch(*rest, seed=seed)
        batch.data["options"] %= 3
        batch.data["prev_options"] %= 3
        _, qo, _, tqo = forward_both(stored, batch)
        stored.target_mac.init_hidden(batch.batch_size)
        with torch.no_grad():
            target_out = stored.target_mac.forward(batch)
        y_stored, greedy_next = stored.option_targets(batch, target_out)
        y_greedy, _ = greedy.option_targets(batch, target_out)
        target_greedy = tqo[:, 1:].argmax(-1, keepdim=True)
        assert torch.equal(greedy_next, target_greedy)
        assert not torch.equal(target_greedy, qo[:, 1:].argmax(-1, keepdim=True))  # online and target choose apart
        all_greedy = (batch["options"][:, :-1] == target_greedy).all(dim=2)[..., 0]
        terminal = batch["terminated"][:, :-1, 0].bool()
        for b, n in enumerate(LENGTHS):
            for t in range(n):
                same = bool(all_greedy[b, t] or terminal[b, t])
                gap = abs(float(y_greedy[b, t] - y_stored[b, t]))
                assert (gap == 0.0) == same, (b, t, gap)
                differs.append(not same)
    assert any(differs) and not all(differs)


def test_option_target_must_be_known():
    with pytest.raises(ValueError, match="config key 'option_target': unknown value 'max'"):
        make_learner(option_target="max")


def test_diagnostics_log_every_term_and_group_and_leave_the_update_unchanged():
    """``log_diagnostics`` adds the per-term gradient stats and the option stats at each log step,
    and the update is the same number for number as without them."""
    params = []
    for flag in (False, True):
        torch.manual_seed(10)
        learner, *rest = make_learner(log_diagnostics=flag, option_trunk_grad=True)
        batch = make_batch(*rest)
        for step in range(3):
            stats = learner.train(batch, t_env=step)
        params.append([p.detach().clone() for p in learner.params])
    for a, b in zip(*params):
        assert torch.equal(a, b)
    groups = ("trunk", "action_head", "option_head", "mixer", "option_mixer")
    for term in ("loss_td", "loss_omega", "loss_lambda"):
        assert sum(stats[f"diag_share_{term}_{g}"] for g in groups) > 0
        for group in groups:
            assert f"diag_adam_share_{term}_{group}" in stats
    for group in groups:
        shares = sum(stats[f"diag_share_{term}_{group}"] for term in ("loss_td", "loss_omega", "loss_lambda"))
        assert shares == pytest.approx(1.0, rel=1e-4)
    assert stats["diag_grad_loss_lambda_trunk"] > 0 and stats["diag_grad_loss_td_option_head"] == 0.0
    assert stats["diag_loss_lambda"] == stats["loss_lambda"]
    assert stats["diag_mixer_slope"] > 0 and stats["diag_option_mixer_slope"] > 0
    for key in ("diag_option_q_spread", "diag_option_entropy", "diag_option_executed_greedy_share",
                "diag_option_greedy_switch_rate", "diag_option_stored_next_greedy_share"):
        assert key in stats and len(learner.logger.values(key)) == 3
    assert 0 <= stats["diag_option_entropy"] <= math.log(2) + 1e-6


def test_kl_grad_scale_keeps_every_value_and_scales_only_the_kl_gradient_by_psis_slope():
    """``kl_grad_scale=option_mixer_slope``: the loss terms are the same numbers, L_lambda's gradient
    on the agent is the plain one times Psi's mean slope |dA_tot/dA^i|, and the other terms'
    gradients are untouched."""
    grads, losses = {}, {}
    for scale in ("none", "option_mixer_slope"):
        torch.manual_seed(11)
        learner, *rest = make_learner(kl_grad_scale=scale, option_trunk_grad=True, mixer_init_scale=0.3)
        batch = make_batch(*rest)
        terms, _ = learner.compute_losses(batch)
        losses[scale] = {k: v.item() for k, v in terms.items()}
        per_term = {}
        for term in ("loss_td", "loss_omega", "loss_lambda"):
            learner.optimiser.zero_grad()
            learner.compute_losses(batch)[0][term].backward(retain_graph=True)
            per_term[term] = [p.grad.clone() if p.grad is not None else torch.zeros_like(p) for p in learner.params]
        grads[scale] = per_term
        learner.diagnosing = True
        slope = learner.compute_losses(batch)[1]["diag_option_mixer_slope"]
    assert losses["none"] == losses["option_mixer_slope"]
    assert 0 < slope < 0.5  # a real scaling, not the identity
    for term in ("loss_td", "loss_omega"):
        assert all(torch.equal(a, b) for a, b in zip(grads["none"][term], grads["option_mixer_slope"][term]))
    plain, scaled = grads["none"]["loss_lambda"], grads["option_mixer_slope"]["loss_lambda"]
    assert any(float(a.abs().sum()) > 0 for a in plain)
    for a, b in zip(plain, scaled):
        # scaled before the backward through the network, so float32 rounds it apart entry by entry
        assert torch.allclose(b, a * slope, rtol=1e-4, atol=1e-5 * float((a * slope).abs().max()))


@pytest.mark.parametrize("alg", ["diomix", "diomix_vdn", "diomix_quick"])
def test_every_diomix_config_trains_the_trunk_with_all_three_terms(alg):
    """Fig. 1c / Algorithm 1 line 11 by default: no DIOMIX config stops L_Omega's or L_lambda's
    gradient at the GRU trunk (the stop-gradient is the ``option_trunk_grad=False`` ablation)."""
    config = build_config(alg, "smax_3m", [])
    assert config["option_trunk_grad"] is True and config["kl_grad_scale"] == "option_mixer_slope"
    torch.manual_seed(12)
    learner, *rest = make_learner(**{k: config[k] for k in ("option_trunk_grad", "kl_grad_scale", "mixer",
                                                            "option_mixer", "mixer_init_scale")})
    batch = make_batch(*rest)
    for term in ("loss_td", "loss_omega", "loss_lambda"):
        assert grads_after(learner, batch, term)["trunk"] > 0, term
