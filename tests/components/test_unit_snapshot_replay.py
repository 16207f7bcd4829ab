"""buffer_obs_dtype=units on real SMAX episodes: the replay buffer stores the env's unit snapshot
instead of obs and state, and what it rebuilds is bit for bit what the env returned."""
import functools
import tempfile

import pytest
import torch

from components.chunk_buffer import EPISODE_START, ChunkReplayBuffer
from components.episode_buffer import ReplayBuffer, storage_bytes
from components.scheme import build_scheme
from envs.smax.snapshot import TAKEN
from main import main
from runs.builder import build_run
from test_lifecycle import assert_resume_is_bit_for_bit
from utils.config import build_config
from utils.logging import Logger, get_console_logger

MAPS = ("3m", "2s3z", "27m_vs_30m", "smacv2_5_units")
STREAMS, CHUNK, BATCHES = 4, 16, 3
REBUILT = ("obs", "state")


@functools.lru_cache(maxsize=None)
def collect(map_name: str) -> tuple[dict, dict, list]:
    """Random-policy training batches (epsilon 1) of one map, written by a units run's runner."""
    torch.manual_seed(0)
    config = build_config("qmix", f"smax_{map_name}", [
        "buffer_obs_dtype=units", "rnn_hidden_dim=16", f"batch_size_run={STREAMS}", "buffer_size=8", "batch_size=8",
        "use_tensorboard=False", "seed=3", f"local_results_path={tempfile.gettempdir()}/unit-snapshot-tests"])
    job = build_run(config, Logger(get_console_logger()), "units")
    batches = [job.runner.run(test_mode=False) for _ in range(BATCHES)]
    job.runner.close_env()
    return job.runner.get_env_info(), type(job.learner.mac).extra_scheme, batches


def make_buffers(env_info: dict, extra: dict, unit: str) -> dict[str, ReplayBuffer]:
    """A units buffer and a float32 one (observations stored as the env returned them) of ``unit``."""
    buffers = {}
    for dtype in ("units", "float32"):
        scheme, groups, preprocess = build_scheme(env_info, extra, dtype)
        if unit == "chunk":
            buffers[dtype] = ChunkReplayBuffer(scheme, groups, 200, CHUNK, env_info["episode_limit"], STREAMS,
                                               preprocess=preprocess, seed=0)
        else:
            buffers[dtype] = ReplayBuffer(scheme, groups, 200, env_info["episode_limit"] + 1, preprocess=preprocess,
                                          seed=0)
    return buffers


def fill(buffers: dict[str, ReplayBuffer], batches: list, wrong=None) -> None:
    """Insert ``batches`` into both buffers; ``wrong(snapshot [B, T, ...]) -> tensor`` alters the
    snapshot the units buffer gets (a plausible mistake in when or where it is taken)."""
    for batch in batches:
        buffers["float32"].insert_episode_batch(batch)
        if wrong is not None:
            batch = batch[0:batch.batch_size]  # a new batch: replacing its fields leaves the true one alone
            for field, info in batch.scheme.items():
                if info.get("unit_snapshot"):
                    batch.data[field] = wrong(field, batch.data[field])
        buffers["units"].insert_episode_batch(batch)


def bits(value: torch.Tensor) -> torch.Tensor:
    return value.contiguous().view(torch.int32)


def mismatched_slots(read, reference) -> torch.Tensor:
    """``[rows, T]`` bool: slots where a rebuilt field differs in any bit from the stored one."""
    differs = torch.zeros(read["filled"].shape[:2], dtype=torch.bool)
    for field in REBUILT:
        a, b = bits(read[field]), bits(reference[field])
        differs |= (a != b).reshape(*a.shape[:2], -1).any(-1)
    return differs


@pytest.mark.parametrize("unit", ["episode", "chunk"])
@pytest.mark.parametrize("map_name", MAPS)
def test_rebuilt_obs_and_state_are_the_envs_bit_for_bit(map_name, unit):
    env_info, extra, batches = collect(map_name)
    buffers = make_buffers(env_info, extra, unit)
    fill(buffers, batches)
    units, reference = buffers["units"], buffers["float32"]
    assert "obs" not in units.data and "state" not in units.data and units.episodes_in_buffer > 0
    rows = units.episodes_in_buffer
    read, stored = units[0:rows], reference[0:rows]
    assert set(read.data) == set(stored.data) | {f for f, info in units.scheme.items() if info.get("unit_snapshot")}
    assert not mismatched_slots(read, stored).any()
    for field in stored.data:
        assert torch.equal(read[field], stored[field]), field
    filled = read["filled"][..., 0].bool()
    if unit == "episode":
        # each row is one env's episode of a runner batch: compare with what the env returned
        # there too, at the transitions, the final slot, the final situation repeated while
        # the batch's longer episodes go on, and the tail the runner never wrote (zeros)
        for k, batch in enumerate(batches):
            for field in REBUILT:
                assert torch.equal(bits(read[field][k * STREAMS:(k + 1) * STREAMS]), bits(batch[field])), field
        after_final = ~filled & (torch.arange(read.max_seq_length) > filled.sum(1, keepdim=True))
        unwritten = read[TAKEN][..., 0] == 0
        assert (after_final & ~unwritten).any() and unwritten.any()
        assert (read["obs"][unwritten] == 0).all() and (read["state"][unwritten] == 0).all()
    else:
        # the rows cut episodes: some start mid-row, and slot L (the next chunk's first) is read too
        assert read[EPISODE_START][:, 1:].any() and not filled.all()
    sample, expected = units.sample(8), reference.sample(8)
    assert not mismatched_slots(sample, expected).any()


def shift_later(field: str, value: torch.Tensor) -> torch.Tensor:
    """The snapshot of slot t - 1 at slot t (one slot late; slot 0 keeps its own)."""
    return torch.cat([value[:, :1], value[:, :-1]], dim=1)


def taken_after_the_step(field: str, value: torch.Tensor) -> torch.Tensor:
    """The snapshot of slot t + 1 at slot t (taken after the step instead of before)."""
    return torch.cat([value[:, 1:], value[:, -1:]], dim=1)


def taken_everywhere(field: str, value: torch.Tensor) -> torch.Tensor:
    """Every slot marked as written: the runner's zero tail rebuilt as if it were a situation."""
    return torch.ones_like(value) if field == TAKEN else value


@pytest.mark.parametrize("unit,wrong", [("episode", shift_later), ("episode", taken_after_the_step),
                                         ("episode", taken_everywhere), ("chunk", shift_later),
                                         ("chunk", taken_after_the_step)])
def test_the_comparison_catches_a_wrong_snapshot(unit, wrong):
    """The check above fails on plausible mistakes (chunk rows have no unwritten slots)."""
    env_info, extra, batches = collect("3m")
    buffers = make_buffers(env_info, extra, unit)
    fill(buffers, batches, wrong)
    rows = buffers["units"].episodes_in_buffer
    read, stored = buffers["units"][0:rows], buffers["float32"][0:rows]
    differs = mismatched_slots(read, stored)
    filled = read["filled"][..., 0].bool()
    if wrong is taken_everywhere:
        assert differs.any() and not (differs & filled).any()  # only the unwritten tail
    else:
        assert (differs & filled).any()


def test_units_storage_is_sized_and_resumes_in_the_buffer():
    env_info, extra, batches = collect("3m")
    # what preflight sizes (the scheme build_scheme gives) is what an episode buffer allocates
    episodes = make_buffers(env_info, extra, "episode")["units"]
    scheme, groups, preprocess = build_scheme(env_info, extra, "units")
    slots = env_info["episode_limit"] + 1
    assert storage_bytes(scheme, groups, preprocess, 200, slots) == sum(v.nbytes for v in episodes.data.values())
    assert storage_bytes(scheme, groups, preprocess, 200, slots) < storage_bytes(*build_scheme(env_info, extra, "uint8"),
                                                                                200, slots)
    buffers = make_buffers(env_info, extra, "chunk")
    fill(buffers, batches)
    units = buffers["units"]
    state = units.state_dict()
    fresh = make_buffers(env_info, extra, "chunk")
    fresh["units"].load_state_dict(state)
    assert not mismatched_slots(fresh["units"].sample(8), units.sample(8)).any()
    with pytest.raises(ValueError, match=r"saved buffer has no field 'state', which this run stores \(the saved run's "
                                         "buffer_obs_dtype"):
        fresh["float32"].load_state_dict(state)
    with pytest.raises(ValueError, match="saved buffer stores field 'state', which this run rebuilds from the env's "
                                         r"unit snapshot \(buffer_obs_dtype differs"):
        fresh["units"].load_state_dict(buffers["float32"].state_dict())


def test_an_env_without_a_snapshot_is_refused_before_anything_runs(capsys):
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "buffer_obs_dtype=units"]) == 2
    err = capsys.readouterr().err
    assert ("config key 'buffer_obs_dtype': buffer_obs_dtype 'units' needs an env whose get_env_info() offers a "
            "unit_snapshot rebuilder") in err and "(env 'mpe_spread')" in err


@pytest.mark.slow
def test_a_units_run_resumes_bit_for_bit(tmp_path):
    args = ["--config=qmix", "--env-config=smax_3m", "with", "buffer_obs_dtype=units", "test_interval=200",
            "test_nepisode=4", "batch_size_run=4", "train_every=50", "batch_size=4", "buffer_size=40",
            "log_interval=200", "runner_log_interval=100", "learner_log_interval=1", "rnn_hidden_dim=16",
            "mixing_embed_dim=8", "hypernet_embed=16", "chunk_length=16", "use_tensorboard=False",
            "keep_checkpoints=0", "seed=7", "save_model_interval=300"]
    assert_resume_is_bit_for_bit(main, args, tmp_path)
