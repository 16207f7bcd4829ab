import imageio.v2 as imageio
import numpy as np
import pytest
import torch

from components.episode_buffer import ReplayBuffer
from controllers.basic_controller import BasicMAC
from envs import REGISTRY as env_registry
from components.scheme import build_scheme
from runs.builder import build_run
from runs.checkpoints import save_run_checkpoint
from runners.episode_runner import EpisodeRunner
from tests_support import CountingEnv, RecordingLogger, make_args
from tools.render_replay import FrameRecorder, main, render_replays, replay_config
from utils.logging import Logger, get_console_logger

TINY = ["rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "use_tensorboard=false"]


def check_gif(path, length):
    """The GIF decodes to ``length + 1`` same-sized, non-blank RGB frames that change over time."""
    frames = imageio.mimread(path)
    assert len(frames) == length + 1
    first = np.asarray(frames[0])[..., :3]
    assert first.ndim == 3 and 200 <= first.shape[0] <= 1000 and 200 <= first.shape[1] <= 1000
    assert all(np.asarray(f).shape == np.asarray(frames[0]).shape for f in frames)
    assert first.std() > 5  # drawn content, not one flat colour
    assert not np.array_equal(first, np.asarray(frames[1])[..., :3])


def test_smax_replays_with_options(tmp_path):
    config = replay_config("diomix_quick", "smax_3m", TINY + ["env_args.max_steps=3"], episodes=2)
    replays = render_replays(config, out=tmp_path / "gifs", show_options=True)
    assert [r.path.name for r in replays] == ["episode_0.gif", "episode_1.gif"]
    for replay in replays:
        assert replay.path.parent == tmp_path / "gifs" and 1 <= replay.length <= 4
        check_gif(replay.path, replay.length)


def test_cli_replays_a_saved_checkpoint_into_results(tmp_path, capsys):
    overrides = TINY + ["env_args.max_steps=3", f"local_results_path={tmp_path}"]
    config = replay_config("qmix", "smax_3m", overrides, episodes=1)
    job = build_run(config, Logger(get_console_logger()), "qmix_run")
    job.runner.t_env = 40
    save_run_checkpoint(job)
    job.runner.close_env()

    argv = ["--config=qmix", "--env-config=smax_3m", "--fps", "8", "--show-options", "with", *overrides,
            f"checkpoint_path={tmp_path / 'models' / 'qmix_run'}"]
    assert main(argv) == 0
    gif = tmp_path / "replays" / "qmix_run" / "40" / "episode_0.gif"
    assert str(gif) in capsys.readouterr().out
    assert len(imageio.mimread(gif)) >= 2


def test_mpe_spread_replay(tmp_path):
    config = replay_config("qmix", "mpe_spread", TINY + ["env_args.max_cycles=3"], episodes=1)
    (replay,) = render_replays(config, out=tmp_path)
    assert replay.length == 3
    check_gif(replay.path, replay.length)


def test_missing_checkpoint_is_a_clear_error(tmp_path, capsys):
    missing = tmp_path / "models" / "no_such_run"
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", f"checkpoint_path={missing}"]) == 2
    err = capsys.readouterr().err
    assert "config error" in err and str(missing) in err


class DrawnCountingEnv(CountingEnv):
    """CountingEnv whose frame of env b is a tiny image holding its step counter."""

    def render(self, index: int = 0) -> np.ndarray:
        return np.full((2, 2, 3), self.t[index], dtype=np.uint8)


@pytest.fixture
def counting_runner(monkeypatch):
    monkeypatch.setitem(env_registry, "counting", lambda batch_size, **kw: DrawnCountingEnv(batch_size, [2, 4], [False, True]))
    args = make_args(env="counting", env_args={}, batch_size_run=2, test_nepisode=2)
    runner = EpisodeRunner(args, RecordingLogger())
    info = runner.get_env_info()
    args = make_args(env="counting", env_args={}, **{k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")})
    scheme, groups, preprocess = build_scheme(info, {})
    buffer = ReplayBuffer(scheme, groups, 1, info["episode_limit"] + 1, preprocess=preprocess)
    runner.setup(buffer.scheme, groups, preprocess, BasicMAC(scheme, groups, args), torch.device("cpu"))
    return runner


def test_on_step_sees_reset_and_every_step(counting_runner):
    calls = []

    def hook(env, batch, t):
        # slot t already holds the situation the hook is shown
        assert torch.equal(batch["obs"][:, t], torch.as_tensor(env.get_obs()))
        calls.append(t)

    batch = counting_runner.run(test_mode=True, on_step=hook)
    assert calls == [0, 1, 2, 3, 4]  # after the reset, then after each step of the longest episode
    assert batch["filled"][:, :, 0].sum(1).tolist() == [2, 4]


def test_recorder_keeps_each_env_until_its_episode_ends(counting_runner):
    recorder = FrameRecorder()
    counting_runner.run(test_mode=True, on_step=recorder)
    assert [int(f[0, 0, 0]) for f in recorder.episode_frames(0, 2)] == [0, 1, 2]
    assert [int(f[0, 0, 0]) for f in recorder.episode_frames(1, 4)] == [0, 1, 2, 3, 4]
