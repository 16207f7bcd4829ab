import numpy as np
import pytest
import torch

from components.episode_buffer import ReplayBuffer
from controllers.basic_controller import BasicMAC
from envs import REGISTRY as env_registry
from components.scheme import build_scheme
from runners.episode_runner import EpisodeRunner
from tests_support import CountingEnv, RecordingLogger, make_args

# Env b of a training batch lasts LENGTHS[b] steps (the test batch: the first 2).
LENGTHS, TRUNCATE = [2, 4, 5], [False, False, True]


class BumpingEnv(CountingEnv):
    """CountingEnv whose every env, running or ended, reports ``bumps`` increment 2**k at the
    k-th step of the batch: env b's true episode sum is 2**LENGTHS[b] - 1, and a sum over an ended
    env's steps, or one shifted by a step, is another number."""

    def reset(self, seed=None):
        super().reset(seed)
        self.steps = 0

    def step(self, actions):
        reward, ended, info = super().step(actions)
        info["episode_stats"] = {"bumps": np.full(self.batch_size, 2.0 ** self.steps)}
        self.steps += 1
        return reward, ended, info


def make_runner(monkeypatch, env_cls=CountingEnv, runner_log_interval=0):
    """(runner, logger) on ``env_cls`` envs of LENGTHS, with a BasicMAC."""
    monkeypatch.setitem(env_registry, "counting",
                        lambda batch_size, **kw: env_cls(batch_size, LENGTHS[:batch_size], TRUNCATE[:batch_size]))
    args = make_args(env="counting", env_args={}, batch_size_run=3, test_nepisode=2,
                     runner_log_interval=runner_log_interval)
    logger = RecordingLogger()
    runner = EpisodeRunner(args, logger)
    info = runner.get_env_info()
    args = make_args(env="counting", env_args={}, batch_size_run=3, test_nepisode=2,
                     runner_log_interval=runner_log_interval, obs_last_action=True,
                     **{k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")})
    scheme, groups, preprocess = build_scheme(info, {})
    mac = BasicMAC(scheme, groups, args)
    buffer = ReplayBuffer(scheme, groups, 10, info["episode_limit"] + 1, preprocess=preprocess)
    runner.setup(buffer.scheme, groups, preprocess, mac, torch.device("cpu"))
    return runner, logger


@pytest.fixture
def runner(monkeypatch):
    return make_runner(monkeypatch)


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


TRAIN_STATS = {"return_mean", "return_std", "ep_length_mean", "won_mean", "epsilon"}
TEST_STATS = {"test_return_mean", "test_return_std", "test_ep_length_mean", "test_won_mean"}


def test_episode_stats_are_summed_over_each_envs_own_steps(monkeypatch):
    runner, logger = make_runner(monkeypatch, BumpingEnv)
    runner.run(test_mode=False)
    # 2**2 - 1, 2**4 - 1, 2**5 - 1: summed over ended steps too, each would be 31; masked by the
    # post-step flags (one step short), 1, 7, 15.
    assert logger.values("bumps_mean") == [pytest.approx((3 + 15 + 31) / 3)]
    assert set(logger.stats) == TRAIN_STATS | {"bumps_mean"}
    runner.run(test_mode=True)
    assert logger.values("test_bumps_mean") == [(3 + 15) / 2]
    assert set(logger.stats) == TRAIN_STATS | TEST_STATS | {"bumps_mean", "test_bumps_mean"}


def test_an_env_without_episode_stats_logs_and_keeps_only_the_runners_stats(runner):
    runner, logger = runner
    runner.run(test_mode=False)
    runner.run(test_mode=True)
    assert set(logger.stats) == TRAIN_STATS | TEST_STATS
    assert set(runner.state_dict()["train_stats"]) == {"return", "ep_length", "won"}


def test_a_stat_named_like_a_runner_stat_is_refused(monkeypatch):
    class Clashing(CountingEnv):
        def step(self, actions):
            reward, ended, info = super().step(actions)
            info["episode_stats"] = {"return": np.zeros(self.batch_size)}
            return reward, ended, info

    runner, _ = make_runner(monkeypatch, Clashing)
    with pytest.raises(ValueError, match=r"episode_stats names \['return'\] clash"):
        runner.run(test_mode=False)


def test_pending_episode_stats_resume_exactly_and_an_older_checkpoint_loads(monkeypatch):
    """Train stats are logged every 20 env steps, and a call takes 11: the first call logs, the
    second's episodes wait in train_stats (so in the checkpoint) for the third's log."""
    straight, straight_log = make_runner(monkeypatch, BumpingEnv, runner_log_interval=20)
    for _ in range(3):
        straight.run(test_mode=False)
    assert straight_log.values("bumps_mean") == [pytest.approx(49 / 3)] * 2

    first, _ = make_runner(monkeypatch, BumpingEnv, runner_log_interval=20)
    first.run(test_mode=False)
    first.run(test_mode=False)
    saved = first.state_dict()
    assert saved["train_stats"]["bumps"] == [3.0, 15.0, 31.0]
    resumed, resumed_log = make_runner(monkeypatch, BumpingEnv, runner_log_interval=20)
    resumed.load_state_dict(saved)
    resumed.run(test_mode=False)
    assert resumed_log.stats["bumps_mean"] == straight_log.stats["bumps_mean"][1:]

    # A checkpoint from before the env reported it: its pending interval logs no partial mean.
    del saved["train_stats"]["bumps"]
    older, older_log = make_runner(monkeypatch, BumpingEnv, runner_log_interval=20)
    older.load_state_dict(saved)
    older.run(test_mode=False)
    assert len(older_log.values("return_mean")) == 1 and older_log.values("bumps_mean") == []
    older.run(test_mode=False)
    older.run(test_mode=False)
    assert older_log.values("bumps_mean") == [pytest.approx(49 / 3)]
