"""Every learner's losses are the same on the chunk unit as on whole episodes: an episode that
starts mid-row resets the hidden state and the previous action, TD and option targets read the
episode's own next slot, and no KL or stability pair crosses the boundary."""
import copy

import numpy as np
import pytest
import torch

from components.chunk_buffer import EPISODE_START, ChunkReplayBuffer
from components.episode_buffer import EpisodeBatch
from tests_support import TINY_INFO, build_learner

LENGTHS = (3, 2)  # episode 0 is truncated by the time limit (bootstraps), episode 1 terminates
LEARNERS = {
    "qmix": dict(mac="basic_mac", agent="rnn", learner="q_learner", mixer="qmix"),
    "diomix": dict(mac="option_mac", agent="option_rnn", learner="option_q_learner", mixer="qmix", n_options=3),
    "diomix_vdn": dict(mac="option_mac", agent="option_rnn", learner="option_q_learner", mixer="vdn", n_options=3),
    "ldsa": dict(mac="ldsa_mac", agent="ldsa", learner="ldsa_learner", mixer="qmix", n_subtasks=3, subtask_dim=8),
}


def make_learner(name: str):
    torch.manual_seed(0)
    return build_learner(TINY_INFO, **LEARNERS[name], rnn_hidden_dim=16, mixing_embed_dim=8, hypernet_embed=16,
                         mixer_init_scale=1.0, obs_last_action=True, learner_log_interval=1)


def two_episodes(scheme, groups, preprocess) -> EpisodeBatch:
    """Two runner-style episodes of LENGTHS (random obs, states, actions, options; some actions unavailable)."""
    rng = np.random.default_rng(0)
    n, limit = len(LENGTHS), TINY_INFO["episode_limit"]
    batch = EpisodeBatch(scheme, groups, n, limit + 1, preprocess=preprocess)
    chosen = rng.integers(0, 3, size=(n, limit + 1, 2))
    for t in range(limit + 1):
        actions = rng.integers(0, 3, size=(n, 2))
        avail = (rng.random((n, 2, 3)) < 0.6).astype(np.uint8)
        avail[np.arange(n)[:, None], np.arange(2), actions] = 1
        batch.update({"obs": rng.normal(size=(n, 2, 4)), "state": rng.normal(size=(n, 5)), "avail_actions": avail}, ts=t)
        if t < limit:
            step = {"actions": actions, "reward": rng.normal(size=n), "filled": np.array([t < k for k in LENGTHS]),
                    "terminated": np.array([t == k - 1 and k < limit for k in LENGTHS])}
            if "options" in scheme:
                step["options"] = chosen[:, t + 1]
            if "prev_options" in scheme:
                step["prev_options"] = chosen[:, t]
            batch.update(step, ts=t)
    return batch


def as_one_chunk(batch: EpisodeBatch, scheme, groups, preprocess) -> EpisodeBatch:
    """Both episodes back to back in one chunk row of one env stream: [e0 ... final0 e1 ... final1]."""
    chunk_length = sum(n + 1 for n in LENGTHS) - 1
    buffer = ChunkReplayBuffer(scheme, groups, 4, chunk_length, TINY_INFO["episode_limit"], 1, preprocess=preprocess)
    for b in range(batch.batch_size):
        buffer.insert_episode_batch(batch[b])
    assert buffer.episodes_in_buffer == 1
    row = buffer.sample(1)
    assert row[EPISODE_START][0, :, 0].tolist() == [1, 0, 0, 0, 1, 0, 0]
    return row


TERMS = {"qmix": ("loss",), "diomix": ("loss_td", "loss_omega", "loss_lambda"),
         "diomix_vdn": ("loss_td", "loss_omega", "loss_lambda"), "ldsa": ("selection_stability", "subtask_diversity")}


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_losses_on_a_chunk_equal_those_on_whole_episodes(name):
    learner, scheme, groups, preprocess = make_learner(name)
    episodes = two_episodes(scheme, groups, preprocess)
    chunk = as_one_chunk(episodes, scheme, groups, preprocess)
    on_chunk_learner, carried_learner = copy.deepcopy(learner), copy.deepcopy(learner)
    on_episodes, _ = learner.compute_losses(episodes)
    on_chunk, _ = on_chunk_learner.compute_losses(chunk)
    for term in TERMS[name]:
        assert on_chunk[term].item() == pytest.approx(on_episodes[term].item(), rel=1e-5), term
    # the test can tell: without the episode start inside the row, e1 continues e0's hidden state
    del chunk.data[EPISODE_START]
    carried, _ = carried_learner.compute_losses(chunk)
    assert any(carried[term].item() != pytest.approx(on_episodes[term].item(), rel=1e-3) for term in TERMS[name])


@pytest.mark.parametrize("name", ["qmix", "diomix", "diomix_vdn"])  # LDSA's training forward draws Gumbel noise
def test_one_update_on_a_chunk_equals_one_on_whole_episodes(name):
    learner, scheme, groups, preprocess = make_learner(name)
    episodes = two_episodes(scheme, groups, preprocess)
    chunk = as_one_chunk(episodes, scheme, groups, preprocess)
    other = copy.deepcopy(learner)
    learner.train(episodes, 0)
    other.train(chunk, 0)
    for a, b in zip(learner.params, other.params):
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-6)


def test_ldsa_subtask_logits_restart_with_the_episode():
    learner, scheme, groups, preprocess = make_learner("ldsa")
    episodes = two_episodes(scheme, groups, preprocess)
    chunk = as_one_chunk(episodes, scheme, groups, preprocess)
    mac = learner.mac
    mac.init_hidden(2)
    per_episode = mac.forward(episodes, test_mode=True)
    mac.init_hidden(1)
    in_chunk = mac.forward(chunk, test_mode=True)
    n0 = LENGTHS[0] + 1
    assert torch.allclose(in_chunk.logits[0, :n0], per_episode.logits[0, :n0], atol=1e-6)
    assert torch.allclose(in_chunk.logits[0, n0:], per_episode.logits[1, :LENGTHS[1] + 1], atol=1e-6)
    assert torch.allclose(in_chunk.q[0, n0:], per_episode.q[1, :LENGTHS[1] + 1], atol=1e-6)
