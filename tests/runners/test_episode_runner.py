import pytest
import torch

from components.episode_buffer import ReplayBuffer
from controllers.basic_controller import BasicMAC
from envs import REGISTRY as env_registry
from components.scheme import build_scheme
from runners.episode_runner import EpisodeRunner
from tests_support import RecordingLogger, make_args


@pytest.fixture
def runner(monkeypatch, counting_env_cls):
    lengths, truncate = [2, 4, 5], [False, False, True]
    monkeypatch.setitem(env_registry, "counting",
                        lambda batch_size, **kw: counting_env_cls(batch_size, lengths[:batch_size] or [5] * batch_size,
                                                                  truncate[:batch_size] or [False] * batch_size))
    args = make_args(env="counting", env_args={}, batch_size_run=3, test_nepisode=2, runner_log_interval=0)
    logger = RecordingLogger()
    runner = EpisodeRunner(args, logger)
    info = runner.get_env_info()
    args = make_args(env="counting", env_args={}, batch_size_run=3, test_nepisode=2, runner_log_interval=0,
                     obs_last_action=True, **{k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")})
    scheme, groups, preprocess = build_scheme(info, {})
    mac = BasicMAC(scheme, groups, args)
    buffer = ReplayBuffer(scheme, groups, 10, info["episode_limit"] + 1, preprocess=preprocess)
    runner.setup(buffer.scheme, groups, preprocess, mac, torch.device("cpu"))
    return runner, logger


def test_batch_layout_filled_terminated_and_t_env(runner):
    runner, logger = runner
    batch = runner.run(test_mode=False)
    assert batch["obs"].shape == (3, 6, 2, 8)
    assert batch["filled"][:, :, 0].tolist() == [[1, 1, 0, 0, 0, 0], [1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 0]]
    # env 2 ends by the time limit: not a terminal for bootstrapping
    assert batch["terminated"][:, :, 0].tolist() == [[0, 1, 0, 0, 0, 0], [0, 0, 0, 1, 0, 0], [0] * 6]
    # the slot after each env's last transition holds its final observation (step counter one-hot)
    assert batch["state"][0, 2].argmax().item() == 2 and batch["state"][1, 4].argmax().item() == 4
    assert batch["state"][2, 5].argmax().item() == 5
    assert runner.t_env == 2 + 4 + 5 and runner.episode == 3
    rewards = batch["reward"][:, :, 0]
    chose_one = (batch["actions"][..., 0] == 1).sum(-1).float() * batch["filled"][:, :, 0]
    assert torch.equal(rewards, chose_one)
    assert logger.values("ep_length_mean") == [pytest.approx(11 / 3)]
    assert logger.values("won_mean") == [pytest.approx(2 / 3)]


def test_actions_respect_availability(runner):
    runner, _ = runner
    for _ in range(20):
        batch = runner.run(test_mode=False)
        assert not (batch["actions"][:, :, 0, 0][batch["filled"][:, :, 0] == 1] == 2).any()


def test_test_mode_uses_test_env_and_does_not_count(runner):
    runner, logger = runner
    batch = runner.run(test_mode=True)
    assert batch.batch_size == 2 and runner.t_env == 0
    assert logger.values("test_ep_length_mean") == [3.0]
    assert logger.values("test_won_mean") == [1.0]


def test_a_non_finite_reward_stops_the_rollout_naming_env_and_step(runner):
    """Before this check a NaN reward (e.g. env_args.reward_scale=.nan) went into the replay buffer."""
    runner, _ = runner
    env_step = runner.env.step

    def nan_for_env_1_at_step_1(actions):
        reward, terminated, info = env_step(actions)
        if runner.env.t.max() == 2:
            reward[1] = float("nan")
        return reward, terminated, info

    runner.env.step = nan_for_env_1_at_step_1
    with pytest.raises(ValueError, match=r"env 1: non-finite reward at step 1: nan"):
        runner.run(test_mode=False)
