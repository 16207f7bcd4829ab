import numpy as np
import pytest
import torch

from components.chunk_buffer import EPISODE_START, ChunkReplayBuffer
from components.episode_buffer import EpisodeBatch
from components.transforms import OneHot

SCHEME = {
    "obs": {"vshape": (2,), "group": "agents"},
    "actions": {"vshape": (1,), "group": "agents", "dtype": torch.long},
    "reward": {"vshape": (1,)},
}
GROUPS = {"agents": 2}
PRE = {"actions": ("actions_onehot", [OneHot(out_dim=3)])}
LIMIT = 5


def episodes(lengths: list[int], tag: float) -> EpisodeBatch:
    """One episode per stream, as the runner returns them: stream b's episode has ``lengths[b]``
    transitions with reward ``tag + 10 b + t`` and obs ``tag + 10 b + t`` at every slot up to its
    final slot (``filled`` 0), zero padding after."""
    n = len(lengths)
    batch = EpisodeBatch(SCHEME, GROUPS, n, LIMIT + 1, preprocess=PRE)
    for t in range(LIMIT + 1):
        value = tag + 10 * np.arange(n) + t
        alive = np.array([t <= k for k in lengths])
        batch.update({"obs": np.where(alive[:, None, None], value[:, None, None], 0) * np.ones((n, 2, 2))}, ts=t)
        if t < LIMIT:
            active = np.array([t < k for k in lengths])
            batch.update({"reward": np.where(active, value, 0), "actions": np.full((n, 2), t % 3), "filled": active},
                         ts=t)
    return batch


def stream_slots(episode_lengths: list[int], tags: list[float], stream: int) -> list[tuple[float, int, int]]:
    """Stream ``stream``'s slots as (obs value, filled, episode_start): each episode's
    transitions, then its final slot."""
    slots = []
    for n, tag in zip(episode_lengths, tags):
        base = tag + 10 * stream
        slots += [(base + t, int(t < n), int(t == 0)) for t in range(n + 1)]
    return slots


def row_slots(buffer: ChunkReplayBuffer, row: int) -> list[tuple[float, int, int]]:
    data = buffer.data
    return [(float(data["obs"][row, t, 0, 0]), int(data["filled"][row, t, 0]), int(data[EPISODE_START][row, t, 0]))
            for t in range(buffer.max_seq_length)]


def make_buffer(size: int = 20, chunk: int = 4, streams: int = 2) -> ChunkReplayBuffer:
    return ChunkReplayBuffer(SCHEME, GROUPS, size, chunk, LIMIT, streams, preprocess=PRE, seed=0)


def test_chunks_cut_each_stream_with_one_shared_slot():
    buffer = make_buffer()
    lengths = [[3, 5], [2, 4], [5, 1]]  # per insert: the episode length of stream 0 and stream 1
    tags = [100.0, 200.0, 300.0]
    for lens, tag in zip(lengths, tags):
        buffer.insert_episode_batch(episodes(lens, tag))
    # rows are stored in the order they complete: per insert, stream 0's chunks, then stream 1's
    expected_rows, cuts = [], {0: 0, 1: 0}
    for k in range(3):
        for b in (0, 1):
            slots = stream_slots([lens[b] for lens in lengths[:k + 1]], tags[:k + 1], b)
            while len(slots) - cuts[b] >= 5:
                expected_rows.append(slots[cuts[b]:cuts[b] + 5])
                cuts[b] += 4
    assert buffer.episodes_in_buffer == len(expected_rows) == 6
    assert [row_slots(buffer, r) for r in range(len(expected_rows))] == expected_rows
    # a transition's next slot is always its own episode's: after each last transition comes its final slot
    for r in range(len(expected_rows)):
        for t in range(4):
            (_, filled, _), (_, _, next_start) = row_slots(buffer, r)[t], row_slots(buffer, r)[t + 1]
            assert not (filled and next_start)
    assert buffer.pending_length.tolist() == [len(stream_slots([l[b] for l in lengths], tags, b)) - cuts[b]
                                              for b in (0, 1)]


def test_rewards_actions_and_onehots_travel_with_their_slots():
    buffer = make_buffer(chunk=3, streams=1)
    buffer.insert_episode_batch(episodes([4], 100.0))
    row = buffer.sample(1)
    assert row["reward"][0, :, 0].tolist() == [100.0, 101.0, 102.0, 103.0]
    assert row["actions"][0, :, 0, 0].tolist() == [0, 1, 2, 0]
    assert row["actions_onehot"][0, 2, 1].tolist() == [0.0, 0.0, 1.0]


def test_ring_overwrites_the_oldest_chunk_and_sampling_takes_distinct_whole_rows():
    buffer = make_buffer(size=3, chunk=2, streams=1)
    for k in range(4):
        buffer.insert_episode_batch(episodes([3], 100.0 * (k + 1)))  # 4 slots per episode: 2 chunks each
    assert buffer.episodes_in_buffer == 3 and buffer.buffer_index == (4 * 2 - 1) % 3
    sample = buffer.sample(3)
    assert sample["obs"].shape == (3, 3, 2, 2)
    starts = sorted(float(v) for v in sample["obs"][:, 0, 0, 0])
    assert len(set(starts)) == 3
    with pytest.raises(ValueError, match="cannot sample 4 chunks from 3"):
        buffer.sample(4)


def test_state_dict_round_trip_keeps_pending_slots_so_resumed_runs_cut_the_same_chunks():
    straight, resumed = make_buffer(), make_buffer()
    batches = [episodes([3, 5], 100.0), episodes([2, 4], 200.0), episodes([5, 1], 300.0)]
    straight.insert_episode_batch(batches[0])
    resumed.insert_episode_batch(batches[0])
    state = resumed.state_dict()
    assert state["pending_length"].tolist() == straight.pending_length.tolist() != [0, 0]
    fresh = make_buffer()
    fresh.load_state_dict(state)
    for batch in batches[1:]:
        straight.insert_episode_batch(batch)
        fresh.insert_episode_batch(batch)
    for field in straight.data:
        assert torch.equal(straight.data[field], fresh.data[field]), field
    assert fresh.sample(3)["obs"].tolist() == straight.sample(3)["obs"].tolist()


def test_bad_inputs_name_what_is_wrong():
    buffer = make_buffer(streams=2)
    with pytest.raises(ValueError, match="2 env streams got a batch of 3 episodes"):
        buffer.insert_episode_batch(episodes([1, 2, 3], 0.0))
    other = make_buffer(streams=3)
    with pytest.raises(ValueError, match="batch_size_run differs"):
        other.load_state_dict(buffer.state_dict())
    with pytest.raises(ValueError, match="chunk_length"):
        make_buffer(chunk=0)
