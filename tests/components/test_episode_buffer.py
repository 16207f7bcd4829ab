import numpy as np
import pytest
import torch

from components.episode_buffer import EpisodeBatch, ReplayBuffer
from components.transforms import OneHot

SCHEME = {
    "obs": {"vshape": (2,), "group": "agents"},
    "actions": {"vshape": (1,), "group": "agents", "dtype": torch.long},
    "reward": {"vshape": (1,)},
}
GROUPS = {"agents": 3}
PRE = {"actions": ("actions_onehot", [OneHot(out_dim=4)])}


def make_batch(n: int, length: int, fill: float, filled_steps: int) -> EpisodeBatch:
    batch = EpisodeBatch(SCHEME, GROUPS, n, length, preprocess=PRE)
    for t in range(filled_steps):
        batch.update({"obs": np.full((n, 3, 2), fill + t), "actions": np.full((n, 3), t % 4),
                      "reward": np.full(n, fill), "filled": np.ones(n)}, ts=t)
    return batch


def test_shapes_dtypes_and_onehot():
    batch = make_batch(2, 5, 1.0, 3)
    assert batch["obs"].shape == (2, 5, 3, 2) and batch["obs"].dtype == torch.float32
    assert batch["actions"].shape == (2, 5, 3, 1) and batch["actions"].dtype == torch.long
    assert batch["actions_onehot"].shape == (2, 5, 3, 4)
    assert batch["actions_onehot"][0, 2, 1].tolist() == [0, 0, 1, 0]
    assert batch["filled"][:, :, 0].tolist() == [[1, 1, 1, 0, 0]] * 2
    assert batch.max_t_filled() == 4


def test_update_subset_of_envs():
    batch = EpisodeBatch(SCHEME, GROUPS, 3, 4, preprocess=PRE)
    batch.update({"reward": np.array([7.0])}, bs=slice(1, 2), ts=0)
    assert batch["reward"][:, 0, 0].tolist() == [0, 7, 0]
    with pytest.raises(KeyError, match="'nope' is not in the batch scheme"):
        batch.update({"nope": 1}, ts=0)


def test_ring_buffer_insert_overwrites_oldest_and_pads():
    buffer = ReplayBuffer(SCHEME, GROUPS, buffer_size=5, max_seq_length=6, preprocess=PRE, seed=0)
    buffer.insert_episode_batch(make_batch(3, 4, 1.0, 3))
    assert buffer.episodes_in_buffer == 3 and buffer.buffer_index == 3
    buffer.insert_episode_batch(make_batch(3, 6, 2.0, 5))
    assert buffer.episodes_in_buffer == 5 and buffer.buffer_index == 1
    # slot 0 was overwritten by the second batch, slots 1-2 hold the first one (padded with zeros)
    assert buffer["reward"][:, 0, 0].tolist() == [2, 1, 1, 2, 2]
    assert buffer["filled"][1, :, 0].tolist() == [1, 1, 1, 0, 0, 0]
    assert buffer["filled"][0, :, 0].tolist() == [1, 1, 1, 1, 1, 0]


def filled_buffer(seed: int) -> ReplayBuffer:
    buffer = ReplayBuffer(SCHEME, GROUPS, buffer_size=10, max_seq_length=3, preprocess=PRE, seed=seed)
    for i in range(10):
        buffer.insert_episode_batch(make_batch(1, 3, float(i), 1))
    return buffer


def test_sample_distinct_uniform_and_seeded():
    buffer = filled_buffer(seed=1)
    assert not buffer.can_sample(11) and buffer.can_sample(10)
    assert sorted(buffer.sample(10)["reward"][:, 0, 0].tolist()) == list(range(10))
    counts = np.zeros(10)
    for _ in range(2000):
        counts[buffer.sample(2)["reward"][:, 0, 0].long().numpy()] += 1
    assert np.allclose(counts / counts.sum(), 0.1, atol=0.02)
    first, second = filled_buffer(seed=3), filled_buffer(seed=3)
    assert all(torch.equal(first.sample(4)["reward"], second.sample(4)["reward"]) for _ in range(5))


def test_sample_too_many_raises_and_cuts_to_the_used_slots():
    buffer = ReplayBuffer(SCHEME, GROUPS, buffer_size=4, max_seq_length=6, preprocess=PRE, seed=0)
    buffer.insert_episode_batch(make_batch(2, 6, 1.0, 2))
    with pytest.raises(ValueError, match="cannot sample 3 episodes from 2"):
        buffer.sample(3)
    short = buffer.sample(2)
    assert short["obs"].shape == (2, 3, 3, 2) and short.max_seq_length == 3
    assert torch.equal(short["filled"][:, :, 0], torch.tensor([[1, 1, 0]] * 2, dtype=torch.uint8))
    assert torch.equal(short["reward"], buffer[0:2]["reward"][:, :3])


def test_buffer_stores_compactly_and_samples_decoded():
    from components.storage import Quantized8Codec

    scheme = {**SCHEME, "obs": {**SCHEME["obs"], "storage": Quantized8Codec(8.0)}}
    buffer = ReplayBuffer(scheme, GROUPS, buffer_size=4, max_seq_length=6, preprocess=PRE, seed=0)
    assert buffer["obs"].dtype == torch.uint8 and buffer["actions"].dtype == torch.int16
    assert "actions_onehot" not in buffer.data and buffer["reward"].dtype == torch.float32
    batch = make_batch(2, 6, 1.0, 4)
    buffer.insert_episode_batch(batch)
    sample = buffer[0:2]
    assert sample["obs"].dtype == torch.float32 and sample["actions"].dtype == torch.long
    assert sample["actions_onehot"].dtype == torch.float32
    for field in ("actions", "actions_onehot", "reward", "filled"):
        assert torch.equal(sample[field], batch[field])
    # obs values 1..4 on a bound of 8: within half a code step
    assert float((sample["obs"] - batch["obs"]).abs().max()) <= 8 / 254
    saved = buffer.state_dict()
    restored = ReplayBuffer(scheme, GROUPS, buffer_size=4, max_seq_length=6, preprocess=PRE, seed=0)
    restored.load_state_dict(saved)
    assert torch.equal(restored["obs"], buffer["obs"])
    plain = ReplayBuffer(SCHEME, GROUPS, buffer_size=4, max_seq_length=6, preprocess=PRE, seed=0)
    with pytest.raises(ValueError, match="'obs' is stored as torch.uint8, this run stores it as torch.float32"):
        plain.load_state_dict(saved)


def test_derived_fields_are_recomputed_where_the_runner_wrote_them_and_not_stored():
    """actions_onehot is not stored: reading a batch rebuilds it from the stored actions at the
    transitions and leaves it zero at the final and padding slots, as the runner's batch has it."""
    from components.episode_buffer import storage_bytes

    buffer = ReplayBuffer(SCHEME, GROUPS, buffer_size=3, max_seq_length=6, preprocess=PRE, seed=0)
    batch = make_batch(2, 5, 1.0, 3)
    batch.update({"actions": np.full((2, 3), 2)}, ts=3)  # written at a slot without a transition
    buffer.insert_episode_batch(batch)
    read = buffer[0:2]
    assert torch.equal(read["actions_onehot"][:, :5], batch["actions_onehot"] * batch["filled"][..., None])
    assert read["actions_onehot"][:, 3:].abs().sum() == 0 and read["actions_onehot"][0, 2, 1].tolist() == [0, 0, 1, 0]
    per_slot = {"obs": 3 * 2 * 4, "actions": 3 * 2, "reward": 4, "filled": 1}
    assert storage_bytes(SCHEME, GROUPS, PRE, 3, 6) == 3 * 6 * sum(per_slot.values())


def test_a_checkpoint_that_stored_the_derived_field_still_loads():
    buffer = ReplayBuffer(SCHEME, GROUPS, buffer_size=3, max_seq_length=6, preprocess=PRE, seed=0)
    buffer.insert_episode_batch(make_batch(2, 6, 1.0, 4))
    state = buffer.state_dict()
    state["data"]["actions_onehot"] = torch.zeros(2, 6, 3, 4, dtype=torch.uint8)
    restored = ReplayBuffer(SCHEME, GROUPS, buffer_size=3, max_seq_length=6, preprocess=PRE, seed=0)
    restored.load_state_dict(state)
    assert torch.equal(restored[0:2]["actions_onehot"], buffer[0:2]["actions_onehot"])
